"""MAVLink bridge between the precision-landing nodes and a PX4 / ArduPilot FCU."""
