<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>powertrain_sim_ros</name>
  <version>0.1.0</version>
  <description>
    ROS 2 Jazzy wrapper of powertrain_sim: the driveline_estimator node (4DOF clutch damper and
    gear rattle model after Li and Singh 2015) for ros2 run and launch files. The physics, bag
    and node code is the Python package powertrain_sim, installed with pip into the same
    environment (pip install -e . at the repository root).
  </description>
  <maintainer email="powertrain-sim@example.com">powertrain_sim developers</maintainer>
  <license>Apache-2.0</license>

  <!-- what powertrain_sim.ros imports (tests/test_ros_ws.py checks the list against the code) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- launch/driveline_estimator.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the rest of powertrain_sim's Python dependencies (numba, mcap, rosbags, ...) come
       with pip install of the project -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
