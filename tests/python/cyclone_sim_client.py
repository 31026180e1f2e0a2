"""A Cyclone DDS client of the sim node, speaking its interface as any foreign ROS 2 tool would.

Services use rmw_cyclonedds' wire convention: topics rq/<name>Request and rr/<name>Reply, and
a request header (client guid, sequence number) before the fields. Loops are bounded in time.

  cyclone_sim_client.py lockstep --domain D --namespace NS
      Resets copy 0 with seed 3, steps it with known actions, sends one bad request, and prints
      the replies as JSON.
  cyclone_sim_client.py streaming --domain D --namespace NS
      Reads the env spec, sends good, NaN and undecodable commands, and prints what the sim
      reported (step records seen, status counters) as JSON.
"""

import argparse
import json
import os
import sys
import time
from dataclasses import asdict

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from ros_types import (
    EnvSpec,
    Float64MultiArray,
    MultiArrayLayout,
    ResetRequest,
    ResetResponse,
    SimStatus,
    StepRecord,
    StepRequest,
    StepResponse,
    Undecodable,
)

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
LATCHED = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


def take_one(reader, deadline, accept=lambda s: True):
    while time.monotonic() < deadline:
        for sample in reader.take(N=100):
            if accept(sample):
                return sample
        time.sleep(0.005)
    raise TimeoutError(f"nothing on {reader.topic.name}")


class ServiceClient:
    """An rmw_cyclonedds-style client: requests carry (guid, sequence); replies echo them."""

    def __init__(self, participant, name, request_type, response_type):
        self.writer = DataWriter(participant, Topic(participant, f"rq{name}Request", request_type), qos=RELIABLE)
        self.reader = DataReader(participant, Topic(participant, f"rr{name}Reply", response_type), qos=RELIABLE)
        self.request_type, self.guid, self.sequence = request_type, int.from_bytes(os.urandom(8), "little") >> 1, 0

    def call(self, deadline, **fields):
        while time.monotonic() < deadline and not self.writer.get_matched_subscriptions():
            time.sleep(0.01)
        self.sequence += 1
        self.writer.write(self.request_type(client_guid=self.guid, sequence=self.sequence, **fields))
        reply = take_one(self.reader, deadline, lambda r: r.client_guid == self.guid and r.sequence == self.sequence)
        return {k: v for k, v in asdict(reply).items() if k not in ("client_guid", "sequence")}


def lockstep(participant, namespace, deadline):
    reset = ServiceClient(participant, namespace + "/reset", ResetRequest, ResetResponse)
    step = ServiceClient(participant, namespace + "/step", StepRequest, StepResponse)
    result = {"reset": reset.call(deadline, env_indices=[0], seeds=[3], demo_ids=["cyclone-00000003"]), "steps": []}
    for t in range(20):
        actions = [((t + k) % 7) / 3.0 - 1.0 for k in range(6)]
        result["steps"].append({"actions": actions, "reply": step.call(deadline, env_indices=[0], actions=actions)})
    result["bad"] = step.call(deadline, env_indices=[9], actions=[0.0] * 6)
    return result


def streaming(participant, namespace, deadline):
    spec = take_one(DataReader(participant, Topic(participant, f"rt{namespace}/env_spec", EnvSpec), qos=LATCHED), deadline)
    records = DataReader(participant, Topic(participant, f"rt{namespace}/step_record", StepRecord), qos=RELIABLE)
    status = DataReader(participant, Topic(participant, f"rt{namespace}/status", SimStatus), qos=RELIABLE)
    commands = DataWriter(participant, Topic(participant, f"rt{namespace}/command", Float64MultiArray), qos=RELIABLE)
    # The malformed writer needs its own participant: one participant holds one type per topic.
    other = DomainParticipant(participant.domain_id)
    malformed = DataWriter(other, Topic(other, f"rt{namespace}/command", Undecodable), qos=RELIABLE)
    while time.monotonic() < deadline and not (commands.get_matched_subscriptions() and malformed.get_matched_subscriptions()):
        time.sleep(0.01)
    layout = MultiArrayLayout(dim=[], data_offset=0)
    commands.write(Float64MultiArray(layout=layout, data=[0.25] * 6))
    time.sleep(0.05)
    commands.write(Float64MultiArray(layout=layout, data=[float("nan")] * 6))
    malformed.write(Undecodable(junk=7))
    time.sleep(0.05)
    commands.write(Float64MultiArray(layout=layout, data=[0.5] * 6))
    applied = take_one(records, deadline, lambda r: list(r.action_applied) == [0.5] * 6)
    counted = take_one(status, deadline, lambda s: s.commands_received >= 3 and s.commands_rejected >= 2)
    still_stepping = take_one(records, deadline, lambda r: r.step > applied.step)
    return {
        "spec": {"task": spec.task, "mode": spec.mode, "action_high": list(spec.action_high)},
        "applied_step": applied.step,
        "later_step": still_stepping.step,
        "status": {k: v for k, v in asdict(counted).items() if k != "header"},
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=["lockstep", "streaming"])
    parser.add_argument("--domain", type=int, required=True)
    parser.add_argument("--namespace", required=True)
    parser.add_argument("--timeout", type=float, default=30.0)
    args = parser.parse_args()
    participant = DomainParticipant(args.domain)
    deadline = time.monotonic() + args.timeout
    run = lockstep if args.mode == "lockstep" else streaming
    print(json.dumps(run(participant, args.namespace, deadline)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
