# The counters of a sim node (or robot bridge), once a second on <ns>/status.
# Bad input is never silent: every rejected or clipped command and request is counted here.
std_msgs/Header header
string mode                  # "streaming" or "lockstep"
uint64 steps                 # control steps taken, over all copies
uint64 episodes              # episodes started
uint64 commands_received
uint64 commands_rejected     # wrong length, NaN or inf: ignored, the previous command holds
uint64 commands_clipped      # values out of bounds: clipped to the action bounds
uint64 command_timeouts      # steps that applied the zero action, no fresh command having come
uint64 commands_late         # written before the episode's first observation went out: ignored
uint64 requests_rejected     # reset or step requests answered with success false
float64 real_time_factor     # sim time over wall time in the last period (streaming)
uint32 step_record_readers    # readers of <ns>/step_record this node has matched (a recorder's
                             # among them): steps reach only readers matched when they are written
# A robot bridge's safety interventions (a sim leaves them at zero):
uint64 joint_states_rejected # malformed, missing a described joint, or no fresh sample of a described
                             # sensor; and malformed odometry or IMU samples: ignored
uint64 commands_rate_limited # commands held to the rate limit on the action change per period
uint64 watchdog_trips        # periods the joint states (or a described sensor) were stale, so the
                             # safe command was sent
uint64 emergency_stops       # times the emergency stop latched
bool emergency_stop_latched  # the safe command is latched until the clear service is called
