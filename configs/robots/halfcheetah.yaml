# HalfCheetah-v5's MuJoCo model as a ros2_control robot: the sim node's stand-in mode
# (`wgail-sim --mode ros2-control --task HalfCheetah-v5`) publishes /joint_states, takes effort commands
# on /effort_controller/commands and serves a std_srvs/Trigger reset. With this description the
# bridge's observations and step records are the task's own (`crates/control/tests/stand_in.rs`).
task: HalfCheetah-v5
control_rate_hz: 20          # the task's control period, 0.05 s
max_episode_steps: 1000      # Gymnasium's time limit
joint_states_topic: /joint_states
observation:
  positions: [rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot]
  velocities: [rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot]
x_position_joint: rootx
action:
  joints: [bthigh, bshin, bfoot, fthigh, fshin, ffoot]
  low: [-1, -1, -1, -1, -1, -1]
  high: [1, 1, 1, 1, 1, 1]
  command_topic: /effort_controller/commands
  interface: effort
  applied_from: effort_state   # the stand-in reports the effort it applied, in command units
reset:
  trigger: /stand_in/reset
command_timeout_s: 0.5
safety:
  joint_state_timeout_s: 0.25     # a loaded 2-core machine delays messages by tens of milliseconds
  safe_command: zero
