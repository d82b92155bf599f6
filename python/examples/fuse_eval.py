"""Fuse robot_localization's Husky bag with its EKF file, evaluate it against the bag's GNSS
fixes, and plot the position error over time (when matplotlib is installed).

    python fuse_eval.py DATA_DIR [error.png]

DATA_DIR holds test1.bag and ekf_bag1.yaml (robot_localization's test data).
"""

import sys
from pathlib import Path

import numpy as np

import reckon

data = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
plot_to = sys.argv[2] if len(sys.argv) > 2 else "husky_error.png"
bag = data / "test1.bag"

# the IMU mount is not in the bag (see its README)
tf = "base_link imu_link 0 -0.3 0.52 1.570796327 0 -1.570796327"
traj = reckon.fuse(bag, config=data / "ekf_bag1.yaml", tf=tf)
print(traj)

metrics = reckon.eval(traj, bag, truth_topic="/fix", align="se2", max_diff=0.05)
ape = metrics["ape"]["stats"] if "stats" in metrics["ape"] else metrics["ape"]
print(f"APE rmse {ape['rmse']:.3f} m over {metrics['pairs']} pairs (se2-aligned, vs /fix)")
print(f"final error {metrics['final_error_m']:.2f} m after {metrics['distance_m']:.0f} m")

# the horizontal error per fix: the fixes from reckon.read in a local tangent plane at the
# first fix (for the plot; eval converts them exactly), the estimate at the nearest stamp moved
# by eval's se2 alignment
fix = reckon.read(bag, topics=["/fix"])["/fix"]
lat0, lon0 = np.radians(fix["latitude"][0]), np.radians(fix["longitude"][0])
r_earth = 6378137.0
east = (np.radians(fix["longitude"]) - lon0) * np.cos(lat0) * r_earth
north = (np.radians(fix["latitude"]) - lat0) * r_earth
idx = np.clip(np.searchsorted(traj.stamps, fix["stamp"]), 0, len(traj) - 1)
rot = np.array(metrics["alignment"]["rotation"])
shift = np.array(metrics["alignment"]["translation"])
p = traj.positions[idx] @ rot.T + shift
err = np.hypot(p[:, 0] - east, p[:, 1] - north)
t = (fix["stamp"] - fix["stamp"][0]) * 1e-9
print(f"horizontal error vs fixes: median {np.median(err):.2f} m, max {err.max():.2f} m")
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no plot")
else:
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(t, err)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("horizontal error (m)")
    ax.set_title(f"Husky, robot_localization EKF file: APE {ape['rmse']:.2f} m vs /fix")
    fig.tight_layout()
    fig.savefig(plot_to)
    print(f"plot written to {plot_to}")
