# The observation an environment copy is in now. Topic <ns>/observation.
std_msgs/Header header       # stamp: sim time of the observation
uint32 env_index
string demo_id               # the episode it belongs to; empty when none was named
uint64 step                  # control steps since the episode's reset
float64[] values             # labelled by EnvSpec.observation_names
bool terminal                # the episode ended here (terminated or truncated): answer it with no command
