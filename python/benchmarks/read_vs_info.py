"""The read target: `reckon.read` of a 1 h simulated MCAP into numpy takes at most 1.5x the
wall time of `reckon info` on the same file, with peak memory at most 1.5x the arrays.

Usage: python python/benchmarks/read_vs_info.py [RECORDING]  (default: simulates 3600 s of
thesis-route, seed 1, into a temporary file). Prints the medians of 5 runs of each and the
ratios; a benchmark, not a test (timings depend on the machine).
"""

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import reckon


def main() -> None:
    tmp = tempfile.mkdtemp()
    try:
        path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(tmp, "sim3600.mcap")
        if len(sys.argv) < 2:
            reckon.simulate("thesis-route", seed=1, duration=3600, path=path)
        exe = shutil.which("reckon") or "reckon"
        info, read = [], []
        cols = None
        for _ in range(5):
            cols = None  # one copy alive at a time: the peak is one read's
            t = time.perf_counter()
            subprocess.run([exe, "info", path], check=True, capture_output=True)
            info.append(time.perf_counter() - t)
            t = time.perf_counter()
            cols = reckon.read(path)
            read.append(time.perf_counter() - t)
        nbytes = sum(a.nbytes for c in cols.values() for a in c.values() if hasattr(a, "nbytes"))
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        i, r = statistics.median(info), statistics.median(read)
        print(f"reckon info {i:.3f} s, reckon.read {r:.3f} s: {r / i:.2f}x (target <= 1.5x)")
        print(f"arrays {nbytes / 1e6:.0f} MB, peak RSS {peak / 1e6:.0f} MB: {peak / nbytes:.2f}x")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
