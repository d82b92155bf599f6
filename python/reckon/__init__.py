"""reckon: dead reckoning for Ackermann ground vehicles, from Python.

The engines are reckon's Rust crates (module ``reckon._native``); every call releases the GIL
while it runs. Errors raise :class:`ReckonError` with the message the ``reckon`` CLI prints.

- :func:`read`: a recording (MCAP, ROS 1 bag, ROS 2 db3 or bag folder, CSV folder) into numpy
  arrays, one dict of columns per topic.
- :func:`simulate`: a scenario into an MCAP recording.
"""

from __future__ import annotations

import json as _json
import os as _os
from typing import Any, Callable, Dict, Iterable, Optional, Union

from . import _native
from ._native import ReckonError, __version__

PathLike = Union[str, "_os.PathLike[str]"]
Progress = Callable[[int, Optional[int]], Any]

__all__ = ["ReckonError", "__version__", "read", "simulate"]


def read(
    path: PathLike,
    topics: Optional[Iterable[str]] = None,
    progress: Optional[Progress] = None,
) -> Dict[str, Dict[str, Any]]:
    """Read a recording into numpy arrays.

    Returns ``{topic: {field: array}}``. Every topic has ``log_time`` and ``stamp`` (int64
    nanoseconds; ``stamp`` is the header stamp, or the log time for a type without header);
    the other fields are float64 columns named by their ROS field path (``angular_velocity.x``,
    ``pose.position.x``, ``twist.linear.x`` …; ``pose.pose.`` folded to ``pose.``), covariances
    as ``(n, 3, 3)`` or ``(n, 6, 6)`` row-major arrays. JointState topics have
    ``position.NAME``, ``velocity.NAME``, ``effort.NAME`` per joint (NaN where a message does
    not give it); TF topics one row per transform with ``header.frame_id`` and
    ``child_frame_id`` as lists.

    ``topics`` keeps only those topics (a topic the recording does not list is an error).
    ``progress(done, total)`` is called about twice a second with the messages read so far and
    the total when the container lists it (``None`` otherwise); an exception it raises stops
    the read and propagates.
    """
    return _native.read(
        _os.fspath(path), None if topics is None else list(topics), progress
    )


def simulate(
    scenario: str = "thesis-route",
    seed: Optional[int] = None,
    duration: Optional[float] = None,
    path: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """Simulate a scenario (built-in name or TOML file) into the MCAP file ``path``.

    The same as ``reckon simulate --scenario SCENARIO [--seed N] [--duration S] -o PATH``:
    same seed, same bytes. Returns the summary ``reckon simulate --json`` prints.
    """
    if path is None:
        raise ReckonError("simulate: path= (the output MCAP file) is required")
    return _json.loads(
        _native.simulate(scenario, _os.fspath(path), seed, duration)
    )
