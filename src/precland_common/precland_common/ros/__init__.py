"""The thin ROS part every node shares: names and QoS, conversions, parameters, start-up tail."""
