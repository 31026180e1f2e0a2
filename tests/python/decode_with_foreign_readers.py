"""Decodes what wgail-ros writes with readers nobody here wrote: mcap-ros2-support and rosbags.

  decode_with_foreign_readers.py payloads
      stdin: a JSON list of {"type": "pkg/msg/Name", "schema": "<ros2msg text>", "payload_hex": "..."}
      stdout: a JSON list of {"mcap_ros2": {...}, "rosbags": {...}}, one per input.
  decode_with_foreign_readers.py rosbags DIR
      stdout: a JSON list of {"topic", "log_time", "message"}, one per message of the rosbag2
      directory, read and deserialized by rosbags from the bag's own schemas.
  decode_with_foreign_readers.py mcap FILE
      stdout: a JSON list of {"topic", "schema", "log_time", "publish_time", "message"}, one per
      message of the MCAP file, decoded by mcap-ros2-support's reader.
"""

import dataclasses
import json
import sys

import numpy as np
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def plain(value):
    """Turns either reader's message objects into JSON-able dicts and lists."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if dataclasses.is_dataclass(value):  # rosbags; its __msgtype__ and UPPERCASE constants are no fields
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.name[0].islower()}
    if hasattr(value, "__slots__"):  # mcap_ros2
        return {name: plain(getattr(value, name)) for name in value.__slots__}
    raise TypeError(f"cannot convert {type(value)}")


def decode_payloads() -> int:
    results = []
    for case in json.load(sys.stdin):
        name, schema, payload = case["type"], case["schema"], bytes.fromhex(case["payload_hex"])
        short = name.replace("/msg/", "/")
        mcap_decoded = generate_dynamic(short, schema)[short](payload)
        typestore = get_typestore(Stores.EMPTY)
        typestore.register(get_types_from_msg(schema, name))
        rosbags_decoded = typestore.deserialize_cdr(payload, name)
        results.append({"mcap_ros2": plain(mcap_decoded), "rosbags": plain(rosbags_decoded)})
    json.dump(results, sys.stdout)
    return 0


def read_mcap(path: str) -> int:
    from mcap_ros2.reader import read_ros2_messages

    rows = []
    for message in read_ros2_messages(path):
        rows.append({
            "topic": message.channel.topic,
            "schema": message.schema.name,
            "log_time": message.log_time_ns,
            "publish_time": message.publish_time_ns,
            "message": plain(message.ros_msg),
        })
    json.dump(rows, sys.stdout)
    return 0


def read_rosbags(path: str) -> int:
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    rows = []
    with AnyReader([Path(path)]) as reader:
        for connection, timestamp, rawdata in reader.messages():
            message = reader.deserialize(rawdata, connection.msgtype)
            rows.append({"topic": connection.topic, "log_time": timestamp, "message": plain(message)})
    json.dump(rows, sys.stdout)
    return 0


def main() -> int:
    if sys.argv[1:2] == ["payloads"]:
        return decode_payloads()
    if sys.argv[1:2] == ["rosbags"] and len(sys.argv) == 3:
        return read_rosbags(sys.argv[2])
    if sys.argv[1:2] == ["mcap"] and len(sys.argv) == 3:
        return read_mcap(sys.argv[2])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
