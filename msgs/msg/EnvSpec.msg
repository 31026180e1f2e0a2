# What an environment (a sim node or a robot bridge) offers. Topic <ns>/env_spec,
# reliable and transient-local: trainers and operators find a sim by its namespace and this spec.
std_msgs/Header header
string task                  # Gymnasium-style id, e.g. HalfCheetah-v5
string mode                  # "streaming" or "lockstep"
uint32 num_envs              # environment copies served; 1 in streaming mode
string[] observation_names   # one label per observation dimension
string[] action_names        # one label per action dimension
float64[] action_low         # inclusive lower bound per action dimension
float64[] action_high        # inclusive upper bound per action dimension
string[] reward_term_names   # labels of StepRecord.reward_terms
float64 control_period_s     # sim time per control step, in seconds
uint32 max_episode_steps     # truncation limit; 0 means none
