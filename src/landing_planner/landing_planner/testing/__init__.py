"""Test and benchmark helpers for the planner core (e.g. ``kinematic_sim``), not flight code.

Nothing in ``landing_planner.core`` or the node imports this package.
"""
