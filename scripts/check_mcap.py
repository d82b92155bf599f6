#!/usr/bin/env python3
"""Independent check of an MCAP file written by reckon (or anyone), using third-party readers.

1. Foxglove's `mcap` + `mcap-ros2-support` decode every message with the schema text stored in
   the file (this is the decoder Foxglove Studio uses).
2. The `rosbags` package (pure-Python rosbag2 reader) opens the file, builds its types from the
   same schema texts and deserialises every message.

Both must succeed for every message and agree on the per-topic counts, which must also match the
file's Statistics record. Prints one JSON object on stdout:
  {"ok": true, "messages": N, "topics": {TOPIC: {"type": T, "count": n}}}
With --dump FILE, also writes every decoded message (mcap-ros2-support's view) as JSON lines
{"topic", "log_time", "publish_time", "msg"} for field-by-field comparison.

Exit status: 0 all good, 1 a check failed (the reason on stderr), 3 the Python packages are
missing (pip install mcap mcap-ros2-support rosbags).
"""

import argparse
import json
import math
import sys
from pathlib import Path


def to_plain(obj):
    """Decoded message (dataclass-like / numpy) to JSON-able plain values."""
    if isinstance(obj, (bool, int, str)) or obj is None:
        return obj
    if isinstance(obj, float):
        if math.isnan(obj):
            return "nan"
        if math.isinf(obj):
            return "inf" if obj > 0 else "-inf"
        return obj
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    if hasattr(obj, "tolist"):
        return to_plain(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [to_plain(x) for x in obj]
    if hasattr(obj, "__slots__"):
        return {k: to_plain(getattr(obj, k)) for k in obj.__slots__ if not k.startswith("_")}
    if hasattr(obj, "__dataclass_fields__"):
        return {k: to_plain(getattr(obj, k)) for k in obj.__dataclass_fields__}
    if hasattr(obj, "__dict__"):
        return {k: to_plain(v) for k, v in vars(obj).items() if not k.startswith("_")}
    return str(obj)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--dump", help="write decoded messages as JSON lines to this file")
    args = ap.parse_args()
    try:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        from rosbags.highlevel import AnyReader
    except ImportError as e:
        print(f"missing python package: {e} (pip install mcap mcap-ros2-support rosbags)",
              file=sys.stderr)
        return 3

    path = Path(args.file)
    counts = {}
    types = {}
    dump = open(args.dump, "w") if args.dump else None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            print(f"{path}: profile {header.profile!r}, expected 'ros2'", file=sys.stderr)
            return 1
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            print(f"{path}: no summary/statistics record", file=sys.stderr)
            return 1
        for ch in summary.channels.values():
            sc = summary.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or sc is None or sc.encoding != "ros2msg":
                print(f"{path}: channel {ch.topic}: encoding {ch.message_encoding}/"
                      f"{sc.encoding if sc else None}", file=sys.stderr)
                return 1
            if "offered_qos_profiles" not in ch.metadata:
                print(f"{path}: channel {ch.topic} lacks offered_qos_profiles", file=sys.stderr)
                return 1
        n = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            types[channel.topic] = schema.name
            n += 1
            if dump:
                dump.write(json.dumps({
                    "topic": channel.topic,
                    "log_time": message.log_time,
                    "publish_time": message.publish_time,
                    "msg": to_plain(decoded),
                }) + "\n")
        stats = summary.statistics
        by_topic_stats = {}
        for cid, c in stats.channel_message_counts.items():
            t = summary.channels[cid].topic
            by_topic_stats[t] = by_topic_stats.get(t, 0) + c
        if by_topic_stats != counts or stats.message_count != n:
            print(f"{path}: statistics {by_topic_stats} != decoded {counts}", file=sys.stderr)
            return 1
    if dump:
        dump.close()

    rb_counts = {}
    with AnyReader([path]) as r:
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            rb_counts[conn.topic] = rb_counts.get(conn.topic, 0) + 1
    if rb_counts != counts:
        print(f"{path}: rosbags counts {rb_counts} != mcap-ros2-support {counts}", file=sys.stderr)
        return 1

    print(json.dumps({
        "ok": True,
        "messages": n,
        "topics": {t: {"type": types[t], "count": c} for t, c in sorted(counts.items())},
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
