from typing import Any, Callable, Dict, List, Optional

__version__: str

class ReckonError(Exception): ...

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
