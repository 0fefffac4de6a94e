"""`wired status`: conditions, servers up or down, each wire's provider and what it uses."""

from __future__ import annotations

import random
import socket

import pytest

from tests.unit.fake_cell import desired_of, lab
from wired.commands.status import status_command
from wired.controller.reconciler import Reconciler
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.render.status_text import status_text


async def test_status_shows_providers_servers_and_a_wire_taken_out_of_the_spec() -> None:
    """A converged cell: each wire names its provider and 'ok', servers say up; a wire then
    taken out of the spec stays listed as NotInSpec with what it still uses, and Ready holds."""
    world = lab()
    r = Reconciler(
        observer=world, effector=world, queue=RetryBook(clock=lambda: 0.0, rng=random.Random(1))
    )
    both = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer")
    )
    book = StatusBook(name="lab")
    await r.reconcile(both)
    book.record(await r.reconcile(both), both, now=1.0)
    text = status_text(book.document())
    assert "  Ready: True (Converged)" in text
    assert "t1/NORTH_CLIENT -> p1/SyncServer  ok" in text
    assert "  p1  up    opc.tcp://p1:4840" in text
    one = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"), prune=False)
    book.record(await r.reconcile(one), one, now=2.0)
    document = book.document()
    [south] = [w for w in document["wires"] if w["required"] == "t1/SOUTH_CLIENT"]
    assert (south["provider"], south["uses"]) == (None, ["p2/SyncServer"])
    wired = south["conditions"][0]
    assert (wired["status"], wired["reason"]) == ("False", "NotInSpec")
    assert "still wired to p2/SyncServer (prune is off: left alone)" in wired["message"]
    ready = next(c for c in document["conditions"] if c["type"] == "Ready")
    assert ready["status"] == "True"
    assert "t1/SOUTH_CLIENT -> -" in status_text(document)


def test_a_down_server_and_a_wrong_wire_read_plainly() -> None:
    """A down server says DOWN; a wire not as the spec says shows its reason and what it uses."""
    document = {
        "metadata": {"name": "lab"},
        "observedGeneration": 2,
        "conditions": [
            {"type": "Ready", "status": "False", "reason": "Drift", "message": "1 wire(s)"}
        ],
        "servers": {"p2": {"endpoint": "opc.tcp://p2:4840", "up": False}},
        "wires": [
            {
                "required": "t1/NORTH_CLIENT",
                "provider": "p2/SyncServer",
                "uses": ["p1/SyncServer"],
                "conditions": [
                    {
                        "type": "Wired",
                        "status": "False",
                        "reason": "ServerUnreachable",
                        "message": "server p2 does not answer: t1/NORTH_CLIENT waits",
                    }
                ],
            }
        ],
    }
    text = status_text(document)
    assert "  p2  DOWN  opc.tcp://p2:4840" in text
    assert (
        "t1/NORTH_CLIENT -> p2/SyncServer  ServerUnreachable  server p2 does not answer:"
        " t1/NORTH_CLIENT waits (uses: p1/SyncServer)" in text
    )


def test_no_daemon_is_one_clear_line(capsys: pytest.CaptureFixture[str]) -> None:
    """With nothing listening, `wired status` exits 1 with one line naming the URL and cause."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"http://127.0.0.1:{port}"
    assert status_command(url) == 1
    out = capsys.readouterr().out.strip()
    assert out.count("\n") == 0
    assert out.startswith(f"no wired daemon answers at {url} (connection refused)")
    assert "urlopen" not in out


@pytest.mark.parametrize(
    ("leadership", "line"),
    [
        (
            {"member": "box-b", "leader": "box-a", "standby": ["box-b"], "coordinationUp": True},
            "  Members: box-a leads, standby box-b (this daemon: box-b)",
        ),
        (
            {"member": "box-a", "leader": None, "standby": [], "coordinationUp": False},
            "  Members: etcd does not answer box-a: no member calls",
        ),
    ],
    ids=["standby", "etcd-down"],
)
def test_an_active_standby_member_says_who_leads(leadership: dict[str, object], line: str) -> None:
    """A member of an active/standby pair names the leader and the standby members; alone,
    no such line."""
    document = {"metadata": {"name": "lab"}, "observedGeneration": 1, "conditions": []}
    assert "Members:" not in status_text(document)
    assert line in status_text({**document, "leadership": leadership}).splitlines()


async def test_a_wire_taken_out_of_the_spec_is_listed_until_it_is_pruned() -> None:
    """With prune on, a wire taken out of the spec is listed as NotInSpec while it is still
    in place, and no longer listed once the daemon has cleared it."""
    world = lab()
    r = Reconciler(
        observer=world, effector=world, queue=RetryBook(clock=lambda: 0.0, rng=random.Random(1))
    )
    both = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer")
    )
    book = StatusBook(name="lab")
    await r.reconcile(both)
    book.record(await r.reconcile(both), both, now=1.0)
    one = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"), prune=True)
    dry = await r.reconcile(one, dry_run=True)
    book.record(dry, one, now=2.0)
    [south] = [w for w in book.document()["wires"] if w["required"] == "t1/SOUTH_CLIENT"]
    assert south["conditions"][0]["reason"] == "NotInSpec"
    await r.reconcile(one)
    book.record(await r.reconcile(one), one, now=3.0)
    assert [w["required"] for w in book.document()["wires"]] == ["t1/NORTH_CLIENT"]
