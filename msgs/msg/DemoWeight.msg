# One demonstration's weights, summarised over its state-action pairs.
string demo_id
string operator_name
uint32 steps
float64 mean_weight
float64 min_weight
float64 max_weight
