"""The PyBullet simulation behind `tdl sim`: a world (world.py) of robot kinds (kinds.py) driven
through pure drive models (drive.py), bridged to ROS 2 topics by one rclpy node (bridge.py)."""
