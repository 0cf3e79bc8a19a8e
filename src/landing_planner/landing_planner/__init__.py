"""Autonomous landing planner (Section III-B of the paper) as a lifecycle node."""
