"""ROS-free shared code: plain Python + numpy; never imports rclpy (test/test_workspace.py checks)."""
