"""Test and benchmark helpers (hostile-message generators); not used by any node."""
