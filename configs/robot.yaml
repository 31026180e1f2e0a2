# A robot on the stack, end to end (`wgail launch configs/robot.yaml`), with the sim node's
# ros2_control stand-in as the robot: it speaks only a robot's side, as mujoco_ros2_control does.
# The format is the demo's (configs/demo.yaml).
#
#   stand_in: Hopper-v5 as a ros2_control robot: /joint_states out, /effort_controller/commands
#             in, /stand_in/reset (std_srvs/Trigger)
#   bridge /robot0 (configs/robots/hopper.yaml) ─ person, teleoperating on the robot's own
#             command topic ─> recorder ─> ${run_dir}/bag
#   bag ─> trainer <─ lockstep train_sim /train0
#   trainer's latest checkpoint ─> policy, driving the robot through the bridge ─> summary
#
# On a real robot, leave out stand_in, point the bridge at your description, and let a person
# at a teleoperation device replace `person` (README, "A real robot").

/**:
  ros__parameters:
    domain: 43             # ROS_DOMAIN_ID; all traffic stays on 127.0.0.1
    loopback: true

stand_in:
  executable: wgail-sim
  stop_after: [policy]
  ros__parameters:
    task: Hopper-v5
    mode: ros2-control
    namespace: /
    controller: effort_controller
    real_time_factor: 1.0
    command_timeout: 2.0   # longer than the bridge's, so the bridge's rules decide

bridge:
  executable: wgail-bridge
  stop_after: [policy]
  ros__parameters:
    robot: ${config_dir}/robots/hopper.yaml
    namespace: /robot0

recorder:
  executable: wgail-recorder
  stop_after: [person]
  ros__parameters:
    output: ${run_dir}/bag
    namespace: /robot0

person:                    # the best shipped expert plays a person at a teleoperation device
  executable: wgail-operator
  ros__parameters:
    checkpoint: ${config_dir}/../experts/Hopper-v5/ckpt3
    namespace: /robot0
    command_topic: /effort_controller/commands
    operator_name: person
    demos: 3
    max_steps: 400
    seed: 0
    wait_for_recorder: true

train_sim:
  executable: wgail-sim
  stop_after: [trainer]
  ros__parameters:
    task: Hopper-v5
    mode: lockstep
    namespace: /train0
    num_envs: 8

trainer:
  executable: wgail-trainer
  start_after: [recorder]
  ros__parameters:
    bag: ${run_dir}/bag
    out: ${run_dir}/train
    sim: /train0
    steps: 204800
    publish_period: 5.0
    set:
      schedule.warmup_steps: 40960
      schedule.interval_steps: 20480
      schedule.stop_steps: 204800
      checkpoint_interval_steps: 102400

policy:                    # the trained policy, driving the robot through the bridge
  executable: wgail-policy
  start_after: [trainer]
  ros__parameters:
    checkpoint: ${run_dir}/train
    namespace: /robot0
    episodes: 1
    out: ${run_dir}/train/evaluation.json

summary:
  executable: wgail
  arguments: [report, "${run_dir}/train"]
  ros_node: false
  start_after: [policy]
  ros__parameters:
    skill: ${config_dir}/../experts/Hopper-v5/ckpt3
