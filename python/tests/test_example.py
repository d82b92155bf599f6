"""The example script runs as it is (on the Husky bag)."""

import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "fuse_eval.py"


def test_fuse_eval_example_runs(husky, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run(
        [sys.executable, str(EXAMPLE), str(husky), str(tmp_path / "error.png")],
        capture_output=True, text=True, env=env,
    )
    assert p.returncode == 0, p.stderr
    assert "APE" in p.stdout
    rmse = float(p.stdout.split("APE rmse ")[1].split()[0])
    # the APE crates/reckon/tests/gnss_real.rs asserts for the same fuse and eval (rl's
    # ekf_bag1.yaml vs /fix, se2-aligned): 21.4 m within 2 %
    assert abs(rmse - 21.4) <= 0.02 * 21.4, p.stdout
