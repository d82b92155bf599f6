import os
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
Progress = Callable[[int, Optional[int]], Any]
Column = Union[npt.NDArray[np.int64], npt.NDArray[np.float64], list[str]]

__version__: str

class ReckonError(Exception):
    """An error of reckon's engines; the message is the one the CLI prints."""

class Trajectory:
    frames: Tuple[str, str]
    summary: Dict[str, Any]
    stamps: npt.NDArray[np.int64]
    positions: npt.NDArray[np.float64]
    orientations: npt.NDArray[np.float64]
    rpy: npt.NDArray[np.float64]
    covariances: npt.NDArray[np.float64]
    velocities: npt.NDArray[np.float64]
    angular_velocities: npt.NDArray[np.float64]
    twist_covariances: npt.NDArray[np.float64]
    @property
    def times(self) -> npt.NDArray[np.float64]: ...
    def __len__(self) -> int: ...
    def write(self, path: PathLike) -> None: ...
    def to_pandas(self) -> Any: ...
    def to_evo(self) -> Any: ...

def read(
    path: PathLike,
    topics: Optional[Iterable[str]] = None,
    progress: Optional[Progress] = None,
) -> Dict[str, Dict[str, Column]]: ...
def fuse(
    path: PathLike,
    filter: Optional[str] = None,
    sensors: Optional[str] = None,
    config: Optional[PathLike] = None,
    tf: Union[None, str, Iterable[str]] = None,
    remap: Union[None, str, Mapping[str, str], Iterable[str]] = None,
    gnss_topic: Optional[str] = None,
    outages: Union[None, str, Iterable[Union[str, Sequence[float]]]] = None,
    progress: Optional[Progress] = None,
    **options: Any,
) -> Trajectory: ...
def eval(
    est: Union[PathLike, Trajectory],
    truth: Union[PathLike, Trajectory],
    align: Optional[str] = None,
    **options: Any,
) -> Dict[str, Any]: ...
def simulate(
    scenario: str = "thesis-route",
    seed: Optional[int] = None,
    duration: Optional[float] = None,
    path: Optional[PathLike] = None,
) -> Dict[str, Any]: ...
def inspect(
    path: PathLike,
    tf: Union[None, str, Iterable[str]] = None,
    remap: Union[None, str, Mapping[str, str], Iterable[str]] = None,
    gnss_topic: Optional[str] = None,
    wheel_topic: Optional[str] = None,
    imu_topic: Optional[str] = None,
) -> Dict[str, Any]: ...
def study(
    scenario: Optional[PathLike] = None,
    seeds: Optional[int] = None,
    filters: Union[None, str, Iterable[str]] = None,
    sensors: Union[None, str, Iterable[str]] = None,
    drift_times: Optional[Iterable[float]] = None,
    recording: Optional[PathLike] = None,
    outages: Union[None, str, Iterable[Union[str, Sequence[float]]]] = None,
    tf: Union[None, str, Iterable[str]] = None,
    remap: Union[None, str, Mapping[str, str], Iterable[str]] = None,
    progress: Optional[Progress] = None,
    **options: Any,
) -> Any: ...  # pandas.DataFrame
def advise(
    require: Union[str, Iterable[str]],
    scenario: Optional[PathLike] = None,
    seeds: Optional[int] = None,
    progress: Optional[Progress] = None,
    **options: Any,
) -> Dict[str, Any]: ...
