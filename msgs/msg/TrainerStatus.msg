# A trainer's progress, once per training iteration on /wgail/trainer_status.
std_msgs/Header header
string run                   # the run directory
string method                # "wgail", "gail", "inverse_d", "confidence" or "bc"
uint64 iteration             # policy updates so far
uint64 env_steps             # env steps so far
uint64 total_steps           # the run's env-step budget
float64 steps_per_second     # env steps per wall second over the last iteration
float64 disc_agent_accuracy  # fraction of agent pairs the discriminator puts above 1/2
float64 disc_demo_accuracy   # fraction of demonstration pairs it puts below 1/2
uint64 weight_estimations    # how many times the weights were re-estimated
float64 mean_episode_return  # of the training episodes that ended in the last iteration (NaN if none)
float64 mean_episode_final_x # their final x-position (NaN if none)
float64 eval_return          # of the latest evaluation (NaN before the first)
float64 eval_final_x         # of the latest evaluation (NaN before the first)
# Wall seconds of the last iteration's phases (a checkpoint's are in the iteration after it)
float64 rollout_s
float64 policy_update_s
float64 discriminator_s      # the discriminator's steps
float64 reward_s             # -log D of the rollout
float64 weight_estimation_s  # Eq. 19 for every demonstrated pair, when due
float64 evaluation_s
float64 checkpoint_s
