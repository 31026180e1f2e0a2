"""A foreign ROS 2 middleware peer for the interop tests: Eclipse Cyclone DDS from PyPI.

Speaks the ROS 2 wire conventions of rmw_cyclonedds: topic `rt/<name>`, DDS type
`<pkg>::msg::dds_::<Name>_`, unkeyed, CDR little-endian. Every loop is bounded in time and
stops by itself. Run with CYCLONEDDS_URI pointing at a loopback-only config.

  cyclone_peer.py echo-demo-weights --domain D [--timeout S]
      Joins late, takes the latest DemoWeights through transient-local, prints it as JSON.
  cyclone_peer.py publish-joint-state --domain D [--timeout S]
      Publishes a known JointState every 50 ms until the timeout.
"""

import argparse
import json
import sys
import time
from dataclasses import asdict

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from ros_types import DemoWeights, Header, JointState, Time


# The JointState the Rust test expects, field for field.
KNOWN_JOINT_STATE = JointState(
    header=Header(stamp=Time(sec=1_700_000_000, nanosec=123_456_789), frame_id="cyclone_base"),
    name=["bthigh", "bshin", "bfoot"],
    position=[0.125, -1.5, 3.0e-7],
    velocity=[1.0, 2.0, -3.25],
    effort=[],
)


def echo_demo_weights(domain: int, timeout: float) -> int:
    participant = DomainParticipant(domain)
    topic = Topic(participant, "rt/wgail/demo_weights", DemoWeights)
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
    )
    reader = DataReader(participant, topic, qos=qos)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        samples = reader.take(N=10)
        if samples:
            print(json.dumps(asdict(samples[-1])), flush=True)
            return 0
        time.sleep(0.02)
    print(f"cyclone_peer: no DemoWeights within {timeout} s", file=sys.stderr)
    return 1


def publish_joint_state(domain: int, timeout: float) -> int:
    participant = DomainParticipant(domain)
    topic = Topic(participant, "rt/joint_states", JointState)
    writer = DataWriter(participant, topic, qos=Qos(Policy.Reliability.Reliable(duration(seconds=1))))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        writer.write(KNOWN_JOINT_STATE)
        time.sleep(0.05)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["echo-demo-weights", "publish-joint-state"])
    parser.add_argument("--domain", type=int, required=True)
    parser.add_argument("--timeout", type=float, default=20.0)
    args = parser.parse_args()
    if args.mode == "echo-demo-weights":
        return echo_demo_weights(args.domain, args.timeout)
    return publish_joint_state(args.domain, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
