# The learned weight of every demonstration, as the trainer last estimated it.
# Topic /wgail/demo_weights, reliable and transient-local (depth 1): a late subscriber gets the latest.
std_msgs/Header header
uint64 iteration
uint64 env_steps
float64 beta
DemoWeight[] demos
