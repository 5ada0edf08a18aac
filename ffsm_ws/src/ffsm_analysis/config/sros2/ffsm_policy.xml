<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access control of an ffsm deployment (namespace /ffsm): who may call what.
     Create a keystore and the enclaves' permissions from it on a ROS 2 install:
       ros2 security create_keystore keystore
       ros2 security create_permission keystore /ffsm/analysis ffsm_policy.xml   (one per enclave)
     and start each process with ROS_SECURITY_KEYSTORE=keystore ROS_SECURITY_ENABLE=true
     ROS_SECURITY_STRATEGY=Enforce and its own enclave (the ROS argument "enclave", see README).
     Not listed = denied: no peer may set the nodes' parameters or publish on mlcc_result.
     test_node_hardening.py checks that the analysis and planner enclaves list exactly what the
     nodes serve and publish. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/ffsm/analysis">
      <profiles>
        <profile ns="/ffsm" node="analysis">
          <services reply="ALLOW">
            <service>evaluate_mlcc</service>
            <service>check_payload_feasibility</service>
            <service>solve_initial_configuration</service>
            <service>optimize_initial_configuration</service>
            <service>describe_robot</service>
            <service>capacity_vs_duration</service>
            <service>time_optimal_timing</service>
          </services>
          <actions execute="ALLOW">
            <action>optimize_initial_configuration</action>
            <action>analyze_capacity</action>
            <action>compute_atlas</action>
            <action>optimize_trajectory</action>
          </actions>
          <topics publish="ALLOW">
            <topic>mlcc_result</topic>
            <topic>goal_rejections</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/ffsm/planner">
      <profiles>
        <profile ns="/ffsm" node="planner">
          <services reply="ALLOW">
            <service>plan_motion</service>
          </services>
          <topics subscribe="ALLOW">
            <topic>mlcc_result</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>joint_trajectory</topic>
            <topic>base_trajectory</topic>
            <topic>joint_states</topic>
            <topic>base_pose</topic>
            <topic>robot_description</topic>
            <topic>markers</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
            <topic>/diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/mission/planner_client">
      <profiles>
        <profile ns="/mission" node="planner_client">
          <services request="ALLOW">
            <service>/ffsm/evaluate_mlcc</service>
            <service>/ffsm/check_payload_feasibility</service>
            <service>/ffsm/solve_initial_configuration</service>
            <service>/ffsm/optimize_initial_configuration</service>
            <service>/ffsm/describe_robot</service>
            <service>/ffsm/capacity_vs_duration</service>
            <service>/ffsm/time_optimal_timing</service>
            <service>/ffsm/plan_motion</service>
          </services>
          <actions call="ALLOW">
            <action>/ffsm/optimize_initial_configuration</action>
            <action>/ffsm/analyze_capacity</action>
            <action>/ffsm/compute_atlas</action>
            <action>/ffsm/optimize_trajectory</action>
          </actions>
          <topics subscribe="ALLOW">
            <topic>/ffsm/mlcc_result</topic>
            <topic>/ffsm/goal_rejections</topic>
            <topic>/ffsm/joint_trajectory</topic>
            <topic>/ffsm/base_trajectory</topic>
            <topic>/ffsm/joint_states</topic>
            <topic>/ffsm/robot_description</topic>
            <topic>/ffsm/markers</topic>
            <topic>/tf</topic>
            <topic>/tf_static</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/rosout</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
