"""Cyclone DDS (PyPI `cyclonedds`) definitions of the ROS 2 types the Python peers speak.

Each mirrors its `.msg`/`.srv` file field for field, under the DDS type name ROS 2 uses,
`<pkg>::msg::dds_::<Name>_`. Service requests and replies start with rmw_cyclonedds' request
header (client guid, sequence number).
"""

from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, int64, sequence, uint8, uint32, uint64


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class ResetRequest(IdlStruct, typename="wgail_msgs::srv::dds_::Reset_Request_"):
    client_guid: uint64
    sequence: int64
    env_indices: sequence[uint32]
    seeds: sequence[uint64]
    demo_ids: sequence[str]


@dataclass
class ResetResponse(IdlStruct, typename="wgail_msgs::srv::dds_::Reset_Response_"):
    client_guid: uint64
    sequence: int64
    success: bool
    message: str
    observation_dim: uint32
    observations: sequence[float64]


@dataclass
class StepRequest(IdlStruct, typename="wgail_msgs::srv::dds_::Step_Request_"):
    client_guid: uint64
    sequence: int64
    env_indices: sequence[uint32]
    actions: sequence[float64]


@dataclass
class StepResponse(IdlStruct, typename="wgail_msgs::srv::dds_::Step_Response_"):
    client_guid: uint64
    sequence: int64
    success: bool
    message: str
    observation_dim: uint32
    observations: sequence[float64]
    rewards: sequence[float64]
    x_positions: sequence[float64]
    terminated: sequence[bool]
    truncated: sequence[bool]


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: uint32
    stride: uint32


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension]
    data_offset: uint32


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: sequence[float64]


@dataclass
class Undecodable(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    """Claims to be a Float64MultiArray but carries one byte: a malformed command."""
    junk: uint8


@dataclass
class EnvSpec(IdlStruct, typename="wgail_msgs::msg::dds_::EnvSpec_"):
    header: Header
    task: str
    mode: str
    num_envs: uint32
    observation_names: sequence[str]
    action_names: sequence[str]
    action_low: sequence[float64]
    action_high: sequence[float64]
    reward_term_names: sequence[str]
    control_period_s: float64
    max_episode_steps: uint32


@dataclass
class StepRecord(IdlStruct, typename="wgail_msgs::msg::dds_::StepRecord_"):
    header: Header
    env_index: uint32
    demo_id: str
    step: uint64
    observation: sequence[float64]
    action_commanded: sequence[float64]
    action_applied: sequence[float64]
    reward: float64
    reward_terms: sequence[float64]
    x_position: float64
    terminated: bool
    truncated: bool


@dataclass
class SimStatus(IdlStruct, typename="wgail_msgs::msg::dds_::SimStatus_"):
    header: Header
    mode: str
    steps: uint64
    episodes: uint64
    commands_received: uint64
    commands_rejected: uint64
    commands_clipped: uint64
    command_timeouts: uint64
    commands_late: uint64
    requests_rejected: uint64
    real_time_factor: float64
    step_record_readers: uint32
    joint_states_rejected: uint64
    commands_rate_limited: uint64
    watchdog_trips: uint64
    emergency_stops: uint64
    emergency_stop_latched: bool


@dataclass
class DemoWeight(IdlStruct, typename="wgail_msgs::msg::dds_::DemoWeight_"):
    demo_id: str
    operator_name: str
    steps: uint32
    mean_weight: float64
    min_weight: float64
    max_weight: float64


@dataclass
class DemoWeights(IdlStruct, typename="wgail_msgs::msg::dds_::DemoWeights_"):
    header: Header
    iteration: uint64
    env_steps: uint64
    beta: float64
    demos: sequence[DemoWeight]


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]
