"""Test and benchmark helpers (synthetic beacon scenes); not used by the node or the tracker core."""
