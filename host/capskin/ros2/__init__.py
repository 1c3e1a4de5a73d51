"""ROS 2 without ROS: key expressions of rmw_zenoh and zenoh-bridge-ros2dds, CDR via rosbags."""
