"""ROS-free core of the bridge: frames, parameters, telemetry, commands, link."""
