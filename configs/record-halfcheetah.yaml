# Records HalfCheetah-v5 demonstrations only, as the demo does for its task, without training:
# `wgail launch configs/record-halfcheetah.yaml --run-dir runs/record-hc` makes the sample bag
# bags/halfcheetah-good-poor (in runs/record-hc/bag). The format is configs/demo.yaml's.
#
#   sim /sim0 ─ good_operator, then poor_operator ─> recorder ─> ${run_dir}/bag

/**:
  ros__parameters:
    domain: 42             # ROS_DOMAIN_ID; all traffic stays on 127.0.0.1
    loopback: true

sim:                       # the streaming sim the operators drive
  executable: wgail-sim
  stop_after: [poor_operator]
  ros__parameters:
    task: HalfCheetah-v5
    mode: streaming
    namespace: /sim0
    real_time_factor: 20.0 # 2.5 ms of wall time per 50 ms control step

recorder:
  executable: wgail-recorder
  stop_after: [poor_operator]
  ros__parameters:
    output: ${run_dir}/bag
    namespace: /sim0

good_operator:             # the best shipped expert, sampling its own Gaussian
  executable: wgail-operator
  ros__parameters:
    checkpoint: ${config_dir}/../experts/HalfCheetah-v5/ckpt3
    namespace: /sim0
    operator_name: good
    confidence: 1.0
    demos: 3
    seed: 0
    wait_for_recorder: true

poor_operator:             # the weakest shipped expert, at about a fifth of the best's final x
  executable: wgail-operator
  start_after: [good_operator]
  ros__parameters:
    checkpoint: ${config_dir}/../experts/HalfCheetah-v5/ckpt1
    namespace: /sim0
    operator_name: poor
    confidence: 0.2
    demos: 3
    seed: 100
    wait_for_recorder: true

