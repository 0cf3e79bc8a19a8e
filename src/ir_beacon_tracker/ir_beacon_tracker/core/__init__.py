"""ROS-free core of the tracker: camera model, detection, geometry, Kalman filter, pipeline.

Never imports rclpy (a test checks this).
"""
