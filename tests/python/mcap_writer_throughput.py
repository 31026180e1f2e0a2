"""The Python mcap writer's throughput, the side-by-side for the recorder benchmark.

  mcap_writer_throughput.py OUT.mcap COUNT PAYLOAD_HEX SCHEMA_FILE

Writes COUNT copies of one CDR payload as sensor_msgs/msg/JointState with the ros2 profile and
zstd chunks, like wgail-bag does, and prints {"messages_per_s", "mb_per_s"} as JSON.
"""

import json
import sys
import time

from mcap.writer import CompressionType, Writer


def main():
    out, count, payload, schema = sys.argv[1], int(sys.argv[2]), bytes.fromhex(sys.argv[3]), open(sys.argv[4], "rb").read()
    start = time.perf_counter()
    with open(out, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="python-mcap")
        schema_id = writer.register_schema(name="sensor_msgs/msg/JointState", encoding="ros2msg", data=schema)
        channel = writer.register_channel(topic="/joint_states", message_encoding="cdr", schema_id=schema_id)
        for i in range(count):
            writer.add_message(channel_id=channel, log_time=i * 1000, publish_time=i * 1000, data=payload, sequence=i)
        writer.finish()
    elapsed = time.perf_counter() - start
    print(json.dumps({"messages_per_s": count / elapsed, "mb_per_s": count * len(payload) / elapsed / 1e6}))


if __name__ == "__main__":
    main()
