#!/usr/bin/env python3
"""Checks for reckon's live tests.

    check_live.py tracks OFFLINE.csv LIVE.csv [--coverage 0.9] [--tol 0.05]
        OFFLINE is `reckon fuse -o X.csv` (t,x,y,...), LIVE the peer's `t,x,y,yaw`. An offline
        stamp is covered when the live track, linearly interpolated between two estimates at
        most --gap s apart, is within --tol m of it; at least --coverage of all offline stamps
        must be covered.
    check_live.py recordings SOURCE.mcap RECORDED.mcap --topics T...
        every topic's messages, in order, have the same CDR payload (so the same values and
        header stamps) in both files, and Foxglove's mcap-ros2-support decodes every message
        of RECORDED.
"""

import argparse
import bisect
import csv
import math
import sys


def read_track(path):
    with open(path) as f:
        rows = [(float(r["t"]), float(r["x"]), float(r["y"])) for r in csv.DictReader(f)]
    rows.sort()
    return rows


def tracks(a):
    off = read_track(a.offline)
    live = read_track(a.live)
    if not off:
        sys.exit(f"{a.offline}: no estimates")
    if len(live) < 2:
        sys.exit(f"{a.live}: {len(live)} estimates received")
    lt = [r[0] for r in live]
    covered = 0
    worst = 0.0
    for t, x, y in off:
        i = bisect.bisect_left(lt, t)
        if i < len(lt) and abs(lt[i] - t) < 1e-9:
            px, py = live[i][1], live[i][2]
        elif 0 < i < len(lt) and lt[i] - lt[i - 1] <= a.gap:
            t0, x0, y0 = live[i - 1]
            t1, x1, y1 = live[i]
            w = (t - t0) / (t1 - t0)
            px, py = x0 + w * (x1 - x0), y0 + w * (y1 - y0)
        else:
            continue
        d = math.hypot(px - x, py - y)
        if d <= a.tol:
            covered += 1
            worst = max(worst, d)
    share = covered / len(off)
    print(f"tracks: {covered}/{len(off)} offline stamps covered ({100 * share:.1f} %), "
          f"largest covered distance {worst:.4f} m; live estimates {len(live)}")
    if share < a.coverage:
        sys.exit(f"coverage {100 * share:.1f} % is below {100 * a.coverage:.0f} %")


def payloads(path, topics):
    from mcap.reader import make_reader

    out = {t: [] for t in topics}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=topics):
            out[channel.topic].append((message.log_time, bytes(message.data)))
    return {t: [d for _, d in sorted(v, key=lambda m: m[0])] for t, v in out.items()}


def recordings(a):
    from mcap_ros2.reader import read_ros2_messages

    src = payloads(a.source, a.topics)
    rec = payloads(a.recorded, a.topics)
    bad = []
    for t in a.topics:
        s, r = src[t], rec[t]
        if not s:
            bad.append(f"{t}: source has no messages")
        elif s != r:
            same = sum(1 for x, y in zip(s, r) if x == y)
            bad.append(f"{t}: {len(r)} recorded vs {len(s)} in source, {same} equal in order")
        else:
            print(f"recordings: {t}: {len(s)} messages equal")
    decoded = sum(1 for _ in read_ros2_messages(a.recorded, topics=a.topics))
    print(f"recordings: mcap-ros2-support decoded {decoded} messages of {a.recorded}")
    if bad:
        sys.exit("; ".join(bad))


def main():
    p = argparse.ArgumentParser()
    sp = p.add_subparsers(dest="cmd", required=True)
    t = sp.add_parser("tracks")
    t.add_argument("offline")
    t.add_argument("live")
    t.add_argument("--coverage", type=float, default=0.9)
    t.add_argument("--tol", type=float, default=0.05)
    t.add_argument("--gap", type=float, default=0.2)
    r = sp.add_parser("recordings")
    r.add_argument("source")
    r.add_argument("recorded")
    r.add_argument("--topics", nargs="+", required=True)
    a = p.parse_args()
    {"tracks": tracks, "recordings": recordings}[a.cmd](a)


if __name__ == "__main__":
    main()
