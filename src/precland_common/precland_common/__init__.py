"""Shared by every package of the workspace: ``core`` (no ROS) and ``ros`` (rclpy and messages)."""
