"""ROS-free core of the landing planner: parameters, phases, scheduling, position control."""
