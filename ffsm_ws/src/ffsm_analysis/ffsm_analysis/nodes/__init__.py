"""ROS 2 nodes of ffsm_analysis."""
