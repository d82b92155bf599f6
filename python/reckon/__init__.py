"""reckon: dead reckoning for Ackermann ground vehicles, from Python.

The engines are reckon's Rust crates (module ``reckon._native``); every call releases the GIL
while it runs. Options are the flags of the matching ``reckon`` command, as keyword arguments
(``max_diff=0.02`` is ``--max-diff 0.02``), with the command's defaults, checks and error
messages: an error raises :class:`ReckonError` with the message the CLI prints.

- :func:`read`: a recording (MCAP, ROS 1 bag, ROS 2 db3 or bag folder, CSV folder) into numpy
  arrays, one dict of columns per topic.
- :func:`fuse`: a filter over a recording, a :class:`Trajectory`.
- :func:`eval`: an estimate (a file or a :class:`Trajectory`) against ground truth, the
  ``reckon eval --json`` object.
- :func:`simulate`: a scenario into an MCAP recording.
- :func:`inspect`: what a recording can support, the ``reckon inspect --json`` object.
- :func:`study`: the Monte-Carlo sensor-set × filter matrix (or one recording's GNSS
  outages), a ``pandas.DataFrame`` in the shape of ``reckon study --csv``.
- :func:`advise`: the cheapest sensor configuration meeting requirements, the
  ``reckon advise --json`` object.

The wheel also installs the ``reckon`` command.
"""

from __future__ import annotations

import io as _io
import json as _json
import os as _os
import sys as _sys
import warnings as _warnings
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

from . import _native
from ._native import ReckonError, __version__

PathLike = Union[str, "_os.PathLike[str]"]
Progress = Callable[[int, Optional[int]], Any]

__all__ = [
    "ReckonError",
    "Trajectory",
    "__version__",
    "advise",
    "eval",
    "fuse",
    "inspect",
    "read",
    "simulate",
    "study",
]


def _flags(options: Mapping[str, Any]) -> List[str]:
    """Keyword arguments as command-line flags: ``a_b=v`` is ``--a-b=v``, ``True`` a bare
    flag, ``False``/``None`` left out, a list joined by commas."""
    out: List[str] = []
    for key, value in options.items():
        if value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            out.append(flag)
        elif isinstance(value, (list, tuple)):
            out.append(flag + "=" + ",".join(str(v) for v in value))
        else:
            out.append(flag + "=" + (_os.fspath(value) if isinstance(value, _os.PathLike) else str(value)))
    return out


def _repeated(flag: str, values: Union[None, str, Iterable[Any]]) -> List[str]:
    if values is None:
        return []
    if isinstance(values, str):
        values = [values]
    return [flag + "=" + str(v) for v in values]


def _remaps(remap: Union[None, str, Mapping[str, str], Iterable[str]]) -> List[str]:
    if isinstance(remap, Mapping):
        remap = [f"{a}:={b}" for a, b in remap.items()]
    return _repeated("--remap", remap)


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
    as ``(n, 3, 3)`` or ``(n, 6, 6)`` row-major arrays; NavSatFix ``status``, ``service`` and
    ``position_covariance_type`` are int64. JointState topics have ``position.NAME``,
    ``velocity.NAME``, ``effort.NAME`` per joint (NaN where a message does not give it); TF
    topics one row per transform with ``header.frame_id`` and ``child_frame_id`` as lists.

    ``topics`` keeps only those topics (a topic the recording does not list is an error).
    ``progress(done, total)`` is called about twice a second with the messages read so far and
    the total when the container lists it (``None`` otherwise); an exception it raises stops
    the read and propagates.
    """
    return _native.read(
        _os.fspath(path), None if topics is None else list(topics), progress
    )


class Trajectory:
    """The estimates of :func:`fuse`, one per stamp, as numpy arrays.

    ``stamps`` (int64 ns), ``positions`` (n, 3), ``orientations`` (n, 4: x, y, z, w),
    ``rpy`` (n, 3), ``covariances`` (n, 6, 6 pose covariance), ``velocities`` and
    ``angular_velocities`` (n, 3, base frame), ``twist_covariances`` (n, 6, 6); ``frames``
    (world, child); ``summary`` is the ``reckon fuse --json`` object.
    """

    def __init__(self, native: "_native.Estimates") -> None:
        self._native = native
        self.frames = native.frames
        self.summary: Dict[str, Any] = _json.loads(native.summary_json)
        self.stamps = native.stamps
        self.positions = native.positions
        self.orientations = native.orientations
        self.rpy = native.rpy
        self.covariances = native.covariances
        self.velocities = native.velocities
        self.angular_velocities = native.angular_velocities
        self.twist_covariances = native.twist_covariances

    def __len__(self) -> int:
        return len(self._native)

    def __repr__(self) -> str:
        return (
            f"<reckon.Trajectory {len(self)} poses, {self.summary.get('filter')}, "
            f"frames {self.frames[0]} -> {self.frames[1]}>"
        )

    @property
    def times(self) -> Any:
        """Stamps in seconds (float64)."""
        return self.stamps * 1e-9

    def write(self, path: PathLike) -> None:
        """Write as ``reckon fuse -o PATH`` does: ``.mcap`` (/odometry/filtered), ``.csv``
        (state and variances) or ``.tum``/``.txt``; the same bytes, the file appearing only
        when complete."""
        self._native.write(_os.fspath(path))

    def to_pandas(self) -> Any:
        """A ``pandas.DataFrame`` with the columns of a TUM file (t, x, y, z, qx, qy, qz, qw),
        roll, pitch, yaw and the base-frame velocities, indexed by the int64 ns stamp."""
        import pandas as pd

        p, q, r, v, w = (
            self.positions,
            self.orientations,
            self.rpy,
            self.velocities,
            self.angular_velocities,
        )
        return pd.DataFrame(
            {
                "t": self.times,
                "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3],
                "roll": r[:, 0], "pitch": r[:, 1], "yaw": r[:, 2],
                "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2],
                "vroll": w[:, 0], "vpitch": w[:, 1], "vyaw": w[:, 2],
            },
            index=pd.Index(self.stamps, name="stamp_ns"),
        )

    def to_evo(self) -> Any:
        """An ``evo.core.trajectory.PoseTrajectory3D`` (needs evo installed)."""
        try:
            from evo.core.trajectory import PoseTrajectory3D
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Trajectory.to_evo needs evo (pip install evo)") from e
        import numpy as np

        q = self.orientations
        return PoseTrajectory3D(
            positions_xyz=np.array(self.positions),
            orientations_quat_wxyz=np.column_stack([q[:, 3], q[:, 0], q[:, 1], q[:, 2]]),
            timestamps=self.times,
        )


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
) -> Trajectory:
    """Run a filter over a recording, as ``reckon fuse PATH [flags]``.

    ``filter``: ekf (default), ukf, eskf or plain; ``sensors`` a preset (``wheel+gyro``, …) or
    ``config`` a robot_localization YAML / reckon TOML; ``tf`` one or more static transforms
    "PARENT CHILD X Y Z ROLL PITCH YAW"; ``remap`` ``{"/from": "/to"}`` or ``["/from:=/to"]``;
    ``outages`` GNSS outages ``["START:END", (start, end)]`` in seconds from the first record.
    Other flags of ``reckon fuse`` as keywords (``imu_profile=``, ``wheels=``, ``node=``,
    ``navsat=``, ``truth_topic=``). ``progress(estimates, None)`` is called about twice a second.
    """
    if isinstance(outages, str):
        outages = [outages]
    outage_flags = [
        "--gnss-outage=" + (o if isinstance(o, str) else f"{o[0]}:{o[1]}")
        for o in (outages or [])
    ]
    flags = (
        [_os.fspath(path)]
        + _flags({"filter": filter, "sensors": sensors, "config": config, "gnss_topic": gnss_topic})
        + _repeated("--tf", tf)
        + _remaps(remap)
        + outage_flags
        + _flags(options)
    )
    return Trajectory(_native.fuse(flags, progress))


def eval(  # noqa: A001 - the command's name
    est: Union[PathLike, Trajectory],
    truth: Union[PathLike, Trajectory],
    align: Optional[str] = None,
    **options: Any,
) -> Dict[str, Any]:
    """Metrics of an estimate against ground truth: the ``reckon eval EST --truth TRUTH
    --json`` object (same keys, same numbers).

    Each side is a file ``reckon eval`` reads (TUM, KITTI, increments CSV, a recording) or a
    :class:`Trajectory` (evaluated as the MCAP ``Trajectory.write`` would give). ``align``:
    none, se2, se3, sim3; other flags as keywords (``relation=``, ``rpe_delta=``,
    ``max_diff=``, ``drift_times=[5, 30]``, ``segments=``, ``topic=``, ``truth_topic=`` …).
    """

    def side(x: Union[PathLike, Trajectory]) -> Any:
        return x._native if isinstance(x, Trajectory) else _os.fspath(x)

    flags = _flags({"align": align, **options})
    return _json.loads(_native.evaluate(side(est), side(truth), flags))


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
    return _json.loads(_native.simulate(scenario, _os.fspath(path), seed, duration))


def inspect(
    path: PathLike,
    tf: Union[None, str, Iterable[str]] = None,
    remap: Union[None, str, Mapping[str, str], Iterable[str]] = None,
    gnss_topic: Optional[str] = None,
    wheel_topic: Optional[str] = None,
    imu_topic: Optional[str] = None,
) -> Dict[str, Any]:
    """What a recording can support: the ``reckon inspect PATH --json`` object."""
    tfs = [tf] if isinstance(tf, str) else list(tf or [])
    remaps = [r.split("=", 1)[1] for r in _remaps(remap)]
    return _json.loads(
        _native.inspect(_os.fspath(path), tfs, remaps, gnss_topic, wheel_topic, imu_topic)
    )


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
) -> Any:
    """Run a study, as ``reckon study [flags] --csv FILE``, into a ``pandas.DataFrame``.

    One row per (seed, sensor set, filter) run with the columns of ``study --csv``:
    ``seed_index``, ``sensors``, ``filter``, ``drift_T_m`` per drift time (NaN where a run has
    no drift at T), ``anees`` and ``filter_wall_s``; the numbers are the CSV's exactly.
    ``df.attrs["summary"]`` is the ``reckon study --json`` object (mean and p95 per row).

    ``scenario`` a built-in name or TOML file; ``filters`` and ``sensors`` lists or
    comma-separated text; ``drift_times`` in seconds. With ``recording=`` the study runs on
    one real recording with GNSS withheld in ``outages`` (``["START:END", (start, end)]`` or
    ``"every=P,length=L"``); give ``gnss_topic=``. Other flags as keywords (``seed=``,
    ``config=``, ``truth_topic=``, ``imu_profile=``). ``progress(seeds_done, seeds)`` is
    called as seeds finish. Configuration warnings become Python warnings.
    """
    import pandas as pd

    def listed(v: Union[None, str, Iterable[Any]]) -> Any:
        return v if v is None or isinstance(v, str) else [str(x) for x in v]

    outage_flags: List[str] = []
    if isinstance(outages, str) and outages.startswith("every="):
        outage_flags = ["--outages=" + outages]
    else:
        for o in [outages] if isinstance(outages, str) else (outages or []):
            outage_flags.append("--outage=" + (o if isinstance(o, str) else f"{o[0]}:{o[1]}"))
    flags = (
        _flags(
            {
                "scenario": scenario,
                "seeds": seeds,
                "filters": listed(filters),
                "sensors": listed(sensors),
                "drift_times": None if drift_times is None else list(drift_times),
                "recording": recording,
            }
        )
        + outage_flags
        + _repeated("--tf", tf)
        + _remaps(remap)
        + _flags(options)
    )
    csv, summary, warnings = _native.study(flags, progress)
    for w in warnings:
        _warnings.warn(w, stacklevel=2)
    df = pd.read_csv(_io.StringIO(csv), **_exact_floats(pd))
    df.attrs["summary"] = _json.loads(summary)
    return df


def _exact_floats(pd: Any) -> Dict[str, str]:
    """read_csv options that give every number exactly as written: pandas 3 parses floats
    exactly by default (and deprecates the option); before it, "round_trip" does."""
    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def advise(
    require: Union[str, Iterable[str]],
    scenario: Optional[PathLike] = None,
    seeds: Optional[int] = None,
    progress: Optional[Progress] = None,
    **options: Any,
) -> Dict[str, Any]:
    """The cheapest sensor configuration meeting every requirement: the ``reckon advise
    --json`` object (same keys, same numbers).

    ``require`` one or more of ``"p95 drift at 30 s <= 2 m"``, ``"final error <= 1 %"``;
    other flags as keywords (``space=``, ``costs=``, ``seed=``, ``min_seeds=``).
    ``progress(filter_runs, most)`` is called as runs finish (``most`` counts every seed of
    every configuration; early stopping ends below it).
    """
    flags = (
        _repeated("--require", require)
        + _flags({"scenario": scenario, "seeds": seeds})
        + _flags(options)
    )
    return _json.loads(_native.advise(flags, progress))


def _cli() -> None:
    """The ``reckon`` command installed with the wheel."""
    _native.run_cli(["reckon"] + _sys.argv[1:])
