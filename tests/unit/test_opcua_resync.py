"""The resync's choice: every server that has not shown it announces its changes, and an
announcer only when no scan has seen it for ANNOUNCER_RESYNC rounds."""

from __future__ import annotations

from wired.opcua.informer import ANNOUNCER_RESYNC, resync_due


def test_servers_without_proof_are_scanned_at_every_resync() -> None:
    """A server that never announced a change of ours is scanned at every round."""
    for round_ in range(1, 3 * ANNOUNCER_RESYNC):
        assert resync_due(["a", "b"], set(), {"a": round_ - 1}, round_) == {"a", "b"}


def test_an_announcer_is_scanned_only_after_a_quiet_stretch() -> None:
    """An announcer last scanned in round 3 is left alone until round 3 + ANNOUNCER_RESYNC,
    and a scan in between (an event, a call) starts its stretch again."""
    seen = {"a": 3, "b": 3}
    due = [r for r in range(4, 4 + 2 * ANNOUNCER_RESYNC) if "a" in resync_due("ab", {"a"}, seen, r)]
    assert due[0] == 3 + ANNOUNCER_RESYNC
    seen["a"] = 10  # scanned for an event meanwhile
    assert "a" not in resync_due("ab", {"a"}, seen, 3 + ANNOUNCER_RESYNC)
    assert "a" in resync_due("ab", {"a"}, seen, 10 + ANNOUNCER_RESYNC)
    assert all("b" in resync_due("ab", {"a"}, seen, r) for r in range(4, 40))


def test_an_announcer_never_scanned_is_due_at_once() -> None:
    """An announcer with no scan on record (its scans failed) is scanned at the next round."""
    assert resync_due(["a"], {"a"}, {}, 1) == {"a"}
