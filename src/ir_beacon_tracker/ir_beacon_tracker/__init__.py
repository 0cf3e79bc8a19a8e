"""IR beacon detection and landing-target state estimation (see README.md)."""
