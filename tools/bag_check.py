#!/usr/bin/env python3
"""Decode every message of a stretch-rig bag with third-party readers, and print what was read.

    usage: bag_check.py BAG_DIR

1. mcap + mcap-ros2-support: the MCAP reference reader (summary, indexes, CRCs) and its
   ros2msg/CDR decoder, from the schemas stored in the file.
2. rosbags: the bag as rosbag2 (metadata.yaml, storage mcap) through AnyReader with the Kilted
   typestore, stretch_rig_msgs types registered from the bag's own definitions.

Prints one `reader topic count` line per topic and reader, plus a few decoded values; exits
non-zero on the first message that does not decode.
"""

import math
import sys
from collections import Counter
from pathlib import Path


def check_mcap(bag: Path) -> Counter:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: Counter = Counter()
    (path,) = sorted(bag.glob("*.mcap"))
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2", header.profile
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg", schema.encoding
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr", channel.message_encoding
            assert "offered_qos_profiles" in channel.metadata, channel.metadata
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            if schema.name == "stretch_rig_msgs/msg/RigState":
                assert decoded.seq >= 1 and decoded.model, decoded
                assert math.isfinite(decoded.tension) or decoded.phase == 255
            elif schema.name == "stretch_rig_msgs/msg/StretchCommand":
                assert decoded.stretch > 0 and decoded.header.stamp.sec > 0, decoded
            elif schema.name == "stretch_rig_msgs/msg/CylinderProfile":
                assert len(decoded.z) == len(decoded.radius) > 0, decoded
        assert sum(counts.values()) == summary.statistics.message_count
        names = [m.name for m in reader.iter_metadata()]
        attachments = [a.name for a in reader.iter_attachments()]
        print(f"mcap metadata {names} attachments {attachments}")
    for topic, n in sorted(counts.items()):
        print(f"mcap {topic} {n}")
    return counts


def check_rosbags(bag: Path) -> Counter:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    typestore = get_typestore(Stores.ROS2_KILTED)
    counts: Counter = Counter()
    with AnyReader([bag], default_typestore=typestore) as reader:
        # Types that are not in the Kilted store come from the bag's own definitions.
        for connection in reader.connections:
            if connection.msgtype not in typestore.fielddefs:
                text = connection.msgdef.data if hasattr(connection.msgdef, "data") else connection.msgdef
                typestore.register(get_types_from_msg(text.split("\n" + "=" * 80)[0], connection.msgtype))
        for connection, timestamp, raw in reader.messages():
            message = typestore.deserialize_cdr(raw, connection.msgtype)
            counts[connection.topic] += 1
            if connection.msgtype == "stretch_rig_msgs/msg/RigState":
                assert message.seq >= 1, message
        for connection in reader.connections:
            assert connection.msgcount == counts[connection.topic], (connection.topic, connection.msgcount)
        print(f"rosbags duration_ns {reader.duration} messages {reader.message_count}")
    for topic, n in sorted(counts.items()):
        print(f"rosbags {topic} {n}")
    return counts


def main() -> int:
    bag = Path(sys.argv[1])
    a = check_mcap(bag)
    b = check_rosbags(bag)
    if a != b:
        print(f"readers disagree: {a} vs {b}", file=sys.stderr)
        return 1
    print(f"ok {sum(a.values())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
