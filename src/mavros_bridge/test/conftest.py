"""Fixtures of the bridge tests (the ROS fixtures are in the workspace's conftest.py)."""

import pytest
from mavros_bridge.fcu_peer import FcuPeer
from mavros_bridge.testing import set_peer_pose


@pytest.fixture
def peer_factory():
    """Factory: peer_factory(port, **FcuPeer kwargs) -> a started pretend FCU sending to the bridge's
    port, posed by set_peer_pose; stopped at teardown."""
    peers = []

    def make(port, **kwargs):
        peer = FcuPeer(f"udpout:127.0.0.1:{port}", **kwargs)
        set_peer_pose(peer)
        peers.append(peer)
        return peer.start()

    yield make
    for p in peers:
        p.stop()
