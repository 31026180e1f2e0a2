# One control step, published by the environment every step in every mode: the source of
# truth for (s, a) pairs. Bags pair states with actions by this record, not by receive times.
# Topic <ns>/step_record.
std_msgs/Header header       # stamp: sim time at which the action was applied
uint32 env_index
string demo_id               # the episode it belongs to; empty when none was named
uint64 step                  # index of this step within the episode, from 0
float64[] observation        # the observation the action was chosen from (before the step)
float64[] action_commanded   # as received, before any clipping
float64[] action_applied     # as applied: clipped to the bounds, or zero after a command timeout
float64 reward               # the environment's own reward
float64[] reward_terms       # labelled by EnvSpec.reward_term_names
float64 x_position           # x of the agent's root body after the step
bool terminated
bool truncated
