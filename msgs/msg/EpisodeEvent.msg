# Delimits a demonstration: one episode, from reset to terminated, truncated or abort.
# Published by whoever starts the demonstration (an operator). Topic <ns>/episode_events,
# reliable.
uint8 START=0
uint8 END=1
uint8 ABORT=2
std_msgs/Header header
uint8 kind                   # START, END or ABORT
string demo_id               # unique across operators and bags, e.g. <operator>-<8 hex digits>
string operator_name
bool has_confidence
float64 confidence           # the operator's quality in [0, 1]; meaningful only when has_confidence
string note                  # free text, e.g. why a demonstration was aborted
