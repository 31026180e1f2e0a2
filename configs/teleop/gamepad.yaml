# An Xbox-style gamepad under the `joy` package's joy_node (`ros2 run joy joy_node`), for the
# Hopper stand-in behind the bridge (configs/robots/hopper.yaml): A starts a demonstration, B ends
# it, X aborts it, and the sticks drive the thigh, leg and foot. `wgail teleop --map` reads it.
joy_topic: /joy
buttons: {start: 0, end: 1, abort: 2}
axes:                         # one per action value: offset + scale · axis
  - {axis: 1, scale: 1.0}     # left stick, up and down: thigh
  - {axis: 4, scale: 1.0}     # right stick, up and down: leg
  - {axis: 3, scale: 1.0}     # right stick, left and right: foot
deadzone: 0.05
# The bridge's <ns>/command, so that its bounds, rate limit and emergency stop apply; the robot's
# own /effort_controller/commands would bypass them.
command_topic: /robot0/command
