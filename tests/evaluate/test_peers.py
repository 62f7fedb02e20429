"""A peer at inference (evaluate.peers): its grasps where its quality map clears its threshold nowhere."""

from __future__ import annotations

from evaluate.peers import Peer
from tests.evaluate.test_cascade import _scene


def test_a_peer_whose_quality_clears_its_threshold_nowhere_still_gives_its_best_peaks(tiny):
    """As the cascade looks again where its first look keeps no object, so a peer is never scored on a grasp it
    was not allowed to make; GR-ConvNet's own decoding returns none there."""
    scene = _scene()
    peer = Peer.from_bundle(tiny.peer)
    peer.conv = {**peer.conv, "peak_threshold": -1e9}  # every peak clears it
    usual = peer(scene.rgb, scene.depth, K=scene.K, top=3)
    assert usual and not any(g.extra for g in usual)
    peer.conv = {**peer.conv, "peak_threshold": 1e9}  # none does
    low = peer(scene.rgb, scene.depth, K=scene.K, top=3)
    assert [g.params.tolist() for g in low] == [g.params.tolist() for g in usual]  # the same best peaks
    assert all(g.extra == {"below_threshold": True} for g in low)  # marked for the trials' report
