"""ROS-free core of the landing planner: parameters, inputs, detectors, phases and their behaviour,
scheduling, position control, and the planner that wires them."""
