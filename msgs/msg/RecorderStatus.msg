# The recorder's counters, once a second on /wgail/recorder_status (reliable, keep last 10).
# Nothing is lost silently: every message dropped on the way to disk is counted here.
std_msgs/Header header
string bag                   # the bag directory being written
uint32 topics                # topics subscribed (each matched to its publishers' QoS)
uint64 messages_received
uint64 messages_written
uint64 messages_dropped      # the queue to the writer thread was full
