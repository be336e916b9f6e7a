"""ROS 2 package wrapper of powertrain_sim (the node lives in powertrain_sim.ros)."""
