import os
from typing import Any, Callable, Dict, Iterable, Optional, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
Progress = Callable[[int, Optional[int]], Any]

__version__: str

class ReckonError(Exception):
    """An error of reckon's engines; the message is the one the CLI prints."""

def read(
    path: PathLike,
    topics: Optional[Iterable[str]] = None,
    progress: Optional[Progress] = None,
) -> Dict[str, Dict[str, Union[npt.NDArray[np.int64], npt.NDArray[np.float64], list[str]]]]: ...
def simulate(
    scenario: str = "thesis-route",
    seed: Optional[int] = None,
    duration: Optional[float] = None,
    path: Optional[PathLike] = None,
) -> Dict[str, Any]: ...
