<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access control for the demo (configs/demo.yaml): each node may do exactly what it
     needs. `wgail security create-enclaves KEYSTORE` with this file as its policy makes every
     enclave below (README, "Security"). Relative names resolve under the profile's ns, and
     ~/x under ns/node, as in ROS 2. -->
<policy version="0.2.0">
  <enclaves>
    <!-- the streaming sim on /sim0: commanded by the operators and the policy -->
    <enclave path="/wgail/sim">
      <profiles>
        <profile ns="/sim0" node="wgail_sim">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics publish="ALLOW"><topic>env_spec</topic><topic>observation</topic><topic>step_record</topic><topic>joint_states</topic><topic>status</topic><topic>/clock</topic></topics>
          <topics subscribe="ALLOW"><topic>command</topic></topics>
          <services reply="ALLOW"><service>reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- the trainer's lockstep sim on /train0: stepped by the trainer only -->
    <enclave path="/wgail/train_sim">
      <profiles>
        <profile ns="/train0" node="wgail_sim">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics publish="ALLOW"><topic>env_spec</topic><topic>observation</topic><topic>step_record</topic><topic>joint_states</topic><topic>status</topic><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>step</service><service>reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- reads everything under /sim0, publishes only its status, serves the demo marks -->
    <enclave path="/wgail/recorder">
      <profiles>
        <profile ns="/wgail" node="recorder">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics subscribe="ALLOW"><topic>/sim0/*</topic></topics>
          <topics publish="ALLOW"><topic>/wgail/recorder_status</topic></topics>
        </profile>
        <profile ns="/sim0" node="recorder_marks">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <services reply="ALLOW"><service>mark_demo</service></services>
          <services request="ALLOW"><service>reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- the operators: drive /sim0 and mark their episodes -->
    <enclave path="/wgail/operator">
      <profiles>
        <profile ns="/sim0" node="wgail_operator">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics subscribe="ALLOW"><topic>env_spec</topic><topic>observation</topic><topic>step_record</topic><topic>status</topic><topic>episode_events</topic><topic>/wgail/recorder_status</topic></topics>
          <topics publish="ALLOW"><topic>command</topic><topic>episode_events</topic></topics>
          <services request="ALLOW"><service>reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- the trained policy, evaluated on /sim0 -->
    <enclave path="/wgail/policy">
      <profiles>
        <profile ns="/sim0" node="wgail_policy">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics subscribe="ALLOW"><topic>env_spec</topic><topic>observation</topic><topic>step_record</topic><topic>status</topic><topic>episode_events</topic><topic>/wgail/recorder_status</topic></topics>
          <topics publish="ALLOW"><topic>command</topic><topic>episode_events</topic></topics>
          <services request="ALLOW"><service>reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- the only publisher of /wgail/demo_weights; steps /train0 -->
    <enclave path="/wgail/trainer">
      <profiles>
        <profile ns="/wgail" node="trainer">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics publish="ALLOW"><topic>/wgail/demo_weights</topic><topic>/wgail/trainer_status</topic></topics>
        </profile>
        <profile ns="/wgail" node="trainer_rollouts">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics subscribe="ALLOW"><topic>/train0/env_spec</topic><topic>/train0/status</topic></topics>
          <services request="ALLOW"><service>/train0/step</service><service>/train0/reset</service></services>
        </profile>
      </profiles>
    </enclave>
    <!-- the live weights table: reads only -->
    <enclave path="/wgail/weights">
      <profiles>
        <profile ns="/wgail" node="weights_watch">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>~/describe_parameters</service><service>~/get_parameter_types</service><service>~/get_parameters</service><service>~/list_parameters</service><service>~/set_parameters</service><service>~/set_parameters_atomically</service></services>
          <topics subscribe="ALLOW"><topic>/wgail/demo_weights</topic><topic>/wgail/trainer_status</topic></topics>
        </profile>
      </profiles>
    </enclave>
    <!-- a person's `wgail demo start|end|abort` on /sim0: the recorder's mark service only
         (the command's node is /wgail/marks_<pid>, hence the patterns) -->
    <enclave path="/wgail/marks">
      <profiles>
        <profile ns="/wgail" node="marks">
          <!-- every node: logging, parameter events, sim time and its parameter services -->
          <topics publish="ALLOW"><topic>/rosout</topic><topic>/parameter_events</topic></topics>
          <topics subscribe="ALLOW"><topic>/clock</topic></topics>
          <services reply="ALLOW"><service>/wgail/marks_*/describe_parameters</service><service>/wgail/marks_*/get_parameter_types</service><service>/wgail/marks_*/get_parameters</service><service>/wgail/marks_*/list_parameters</service><service>/wgail/marks_*/set_parameters</service><service>/wgail/marks_*/set_parameters_atomically</service></services>
          <services request="ALLOW"><service>/sim0/mark_demo</service></services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
