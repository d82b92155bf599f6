from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class ReckonError(Exception): ...

class Estimates:
    stamps: npt.NDArray[np.int64]
    positions: npt.NDArray[np.float64]
    orientations: npt.NDArray[np.float64]
    rpy: npt.NDArray[np.float64]
    covariances: npt.NDArray[np.float64]
    velocities: npt.NDArray[np.float64]
    angular_velocities: npt.NDArray[np.float64]
    twist_covariances: npt.NDArray[np.float64]
    frames: Tuple[str, str]
    summary_json: str
    def __len__(self) -> int: ...
    def write(self, path: str) -> None: ...

def read(
    path: str,
    topics: Optional[List[str]] = None,
    progress: Optional[Callable[[int, Optional[int]], Any]] = None,
) -> Dict[str, Dict[str, Any]]: ...
def simulate(
    scenario: str = "thesis-route",
    path: Optional[str] = None,
    seed: Optional[int] = None,
    duration: Optional[float] = None,
) -> str: ...
def fuse(
    flags: List[str], progress: Optional[Callable[[int, Optional[int]], Any]] = None
) -> Estimates: ...
def evaluate(est: Any, truth: Any, flags: List[str]) -> str: ...
def inspect(
    path: str,
    tf: List[str],
    remap: List[str],
    gnss_topic: Optional[str] = None,
    wheel_topic: Optional[str] = None,
    imu_topic: Optional[str] = None,
) -> str: ...
def study(
    flags: List[str], progress: Optional[Callable[[int, Optional[int]], Any]] = None
) -> Tuple[str, str, List[str]]: ...
def advise(
    flags: List[str], progress: Optional[Callable[[int, Optional[int]], Any]] = None
) -> str: ...
def run_cli(argv: List[str]) -> None: ...
