"""The editor's routes without a browser: preview and confirm, undo, ranking, refusals."""

from __future__ import annotations

import time
from typing import Any

from tests.unit.fake_cell import FakeCapability, FakeServer, FakeWorld, desired_of
from tests.web.test_routes import SPEC, TOKEN, editing, pick, reading, tokened
from wired.controller.reconciler import Reconciler
from wired.controller.retries import RetryBook
from wired.model.desired import Desired, Ref
from wired.web.edit import digest_of, previous_path
from wired.web.ranking import ranked

__all__ = ["editing", "reading", "tokened"]  # the fixtures, shared with test_routes

WIRED_SOUTH = SPEC.replace(
    "policy:", "  - {required: t1/SOUTH_CLIENT, provided: p2/SyncServer}\npolicy:"
)


async def test_the_preview_is_the_exact_diff_and_only_the_confirm_writes(editing: Any) -> None:
    """The preview's diff is the unified diff of the file, names the digest it applies to and
    writes nothing; the edit naming that digest writes exactly the previewed change."""
    page, client = editing
    reply = await client.post("/api/preview", json=pick(page))
    assert reply.status == 200
    shown = await reply.json()
    assert shown["base"] == page.digest
    assert shown["diff"].splitlines() == [
        "--- a/spec.yaml",
        "+++ b/spec.yaml",
        "@@ -8,4 +8,5 @@",
        '   p2: {endpoint: "opc.tcp://p2:4840"}',
        " wires:   # who feeds whom",
        "   - {required: t1/NORTH_CLIENT, provided: p1/SyncServer}",
        "+  - {required: t1/SOUTH_CLIENT, provided: p2/SyncServer}",
        " policy: {prune: true}",
    ]
    assert page.spec.read_text() == SPEC
    assert not previous_path(page.spec).exists()
    written = await client.post("/api/edit", json=pick(page, digest=shown["base"]))
    assert written.status == 200, await written.text()
    assert page.spec.read_text() == shown["yaml"] == WIRED_SOUTH
    assert (await written.json())["digest"] == shown["digest"]


async def test_a_stale_preview_is_refused_and_changes_nothing(editing: Any) -> None:
    """A file changed between the preview and the confirm makes the confirm 409; the hand
    edit stays, and no previous spec is kept."""
    page, client = editing
    shown = await (await client.post("/api/preview", json=pick(page))).json()
    by_hand = SPEC.replace("# a hand-kept spec", "# a hand-kept spec, edited meanwhile")
    page.spec.write_text(by_hand)
    reply = await client.post("/api/edit", json=pick(page, digest=shown["base"]))
    assert reply.status == 409
    assert "the spec changed since this page read it" in await reply.text()
    assert page.spec.read_text() == by_hand
    assert not previous_path(page.spec).exists()
    assert page.emitted == []


async def test_an_edit_keeps_the_previous_spec_and_undo_restores_it_byte_for_byte(
    editing: Any,
) -> None:
    """After an edit SPEC.previous holds the old bytes; the undo preview shows the reverse
    diff, the undo restores the file byte for byte, emits spec.undone and leaves nothing to
    undo."""
    page, client = editing
    original = page.spec.read_bytes()
    assert (await client.post("/api/edit", json=pick(page))).status == 200
    assert previous_path(page.spec).read_bytes() == original
    now = digest_of(page.spec.read_bytes())
    shown = await (await client.post("/api/undo/preview", json={"digest": now})).json()
    assert "-  - {required: t1/SOUTH_CLIENT, provided: p2/SyncServer}\n" in shown["diff"]
    assert (shown["base"], shown["digest"]) == (now, digest_of(original))
    assert page.spec.read_text() == WIRED_SOUTH  # a preview writes nothing
    reply = await client.post("/api/undo", json={"digest": shown["base"], "by": "tester"})
    assert reply.status == 200, await reply.text()
    assert page.spec.read_bytes() == original
    assert not previous_path(page.spec).exists()
    assert page.emitted[-1]["event"] == "spec.undone"
    assert page.emitted[-1]["by"] == "tester"
    again = await client.post("/api/undo/preview", json={"digest": digest_of(original)})
    assert again.status == 404
    assert (await again.text()).startswith("nothing to undo")


async def test_nothing_to_undo_is_a_clear_404(editing: Any) -> None:
    """Without an edit from the page, undo (preview or write) is 404 saying so; no file."""
    page, client = editing
    for route in ("/api/undo/preview", "/api/undo"):
        reply = await client.post(route, json={"digest": page.digest})
        assert reply.status == 404
        assert "nothing to undo" in await reply.text()
    assert page.spec.read_text() == SPEC


async def test_a_stale_undo_is_refused(editing: Any) -> None:
    """An undo naming a digest that is not the file's is 409 and restores nothing."""
    page, client = editing
    assert (await client.post("/api/edit", json=pick(page))).status == 200
    reply = await client.post("/api/undo", json={"digest": page.digest})  # the old digest
    assert reply.status == 409
    assert page.spec.read_text() == WIRED_SOUTH
    assert previous_path(page.spec).exists()


async def test_an_undo_that_would_not_validate_is_refused(editing: Any) -> None:
    """A previous spec that is no longer valid is 422 naming why; the spec stays."""
    page, client = editing
    assert (await client.post("/api/edit", json=pick(page))).status == 200
    previous_path(page.spec).write_text("apiVersion: wired/v1\nkind: Nonsense\n")
    now = digest_of(page.spec.read_bytes())
    reply = await client.post("/api/undo", json={"digest": now})
    assert reply.status == 422
    assert "would not validate" in await reply.text()
    assert page.spec.read_text() == WIRED_SOUTH


async def test_undo_without_allow_edit_is_refused(reading: Any) -> None:
    """Undo is 403 without --allow-edit, as an edit is."""
    page, client = reading
    reply = await client.post("/api/undo", json={"digest": page.digest})
    assert reply.status == 403
    assert "--allow-edit" in await reply.text()


async def test_undo_is_guarded_as_an_edit_is(tokened: Any) -> None:
    """Undo is 401 without the token, 403 from another origin, 415 as a form, 400 without a
    digest; nothing is restored."""
    page, client = tokened
    bearer = {"Authorization": f"Bearer {TOKEN}"}
    assert (await client.post("/api/edit", json=pick(page), headers=bearer)).status == 200
    now = digest_of(page.spec.read_bytes())
    assert (await client.post("/api/undo", json={"digest": now})).status == 401
    other = {**bearer, "Origin": "http://evil.example"}
    assert (await client.post("/api/undo", json={"digest": now}, headers=other)).status == 403
    assert (await client.post("/api/undo", data={"a": "b"}, headers=bearer)).status == 415
    assert (await client.post("/api/undo", json={}, headers=bearer)).status == 400
    assert page.spec.read_text() == WIRED_SOUTH


async def test_bad_picks_are_named_and_change_nothing(editing: Any) -> None:
    """An unknown capability, a provider that is not compatible, and a stale digest are
    refused in words naming the problem; the file stays."""
    page, client = editing
    unknown = await client.post("/api/preview", json=pick(page, required="t1/NOWHERE"))
    assert (unknown.status, await unknown.text()) == (
        422,
        "t1/NOWHERE is not a required capability of the cell\n",
    )
    taken = await client.post("/api/edit", json=pick(page, provider="p1/SyncServer"))
    assert taken.status == 422
    assert "p1/SyncServer is not a compatible provider" in await taken.text()
    stale = await client.post("/api/preview", json=pick(page, digest="0" * 64))
    assert stale.status == 409
    assert page.spec.read_text() == SPEC
    assert page.emitted == []


async def test_candidates_come_ranked_with_their_reasons(reading: Any) -> None:
    """For the wired side, the plotter it uses comes first, saying so, then the free one."""
    _, client = reading
    found = await (
        await client.get("/api/candidates", params={"required": "t1/NORTH_CLIENT"})
    ).json()
    assert found["order"].startswith("same type first")
    assert [(c["rank"], c["provider"]) for c in found["candidates"]] == [
        (1, "p1/SyncServer"),
        (2, "p2/SyncServer"),
    ]
    uses, free = found["candidates"]
    assert uses["reasons"][1:] == [
        "used by this consumer now, as the spec says",
        "room: keeps this consumer (used by 1 of 1)",
    ]
    assert free["reasons"][1:] == ["room: 1 free (used by 0 of 1)"]
    assert uses["reasons"][0].startswith("same type")


async def test_ranked_puts_type_then_use_then_room() -> None:
    """Exact types before a declared-compatible one, the provider in use before the others,
    then most room (unlimited first), each with its reason."""
    other = "urn:other:Sync"
    world = FakeWorld(
        {
            "t1": FakeServer(
                "t1", {s: FakeCapability(s, provided=False) for s in ("A_CLIENT", "B_CLIENT")}
            ),
            "p1": FakeServer("p1", {"S": FakeCapability("S", provided=True, max_wirings=1)}),
            "p2": FakeServer("p2", {"S": FakeCapability("S", provided=True)}),
            "p3": FakeServer("p3", {"S": FakeCapability("S", provided=True, type=other)}),
            "p4": FakeServer("p4", {"S": FakeCapability("S", provided=True, max_wirings=2)}),
        }
    )
    plain = desired_of(world, ("t1/A_CLIENT", "p1/S"))
    sync = world.servers["t1"].capabilities["A_CLIENT"].type
    desired = Desired(
        endpoints=plain.endpoints,
        wires=plain.wires,
        prune=True,
        compatible={sync: frozenset({other})},
    )
    reconciler = Reconciler(observer=world, effector=world, queue=RetryBook(clock=time.monotonic))
    await reconciler.reconcile(desired)
    report = await reconciler.reconcile(desired)
    actual = report.after or report.actual
    a = ranked(desired, actual, Ref.parse("t1/A_CLIENT"))
    assert [e["provider"] for e in a] == ["p1/S", "p2/S", "p4/S", "p3/S"]
    assert a[0]["reasons"][1] == "used by this consumer now, as the spec says"
    assert a[1]["reasons"][1] == "room: unlimited (used by 0)"
    assert a[2]["reasons"][1] == "room: 2 free (used by 0 of 2)"
    assert a[3]["reasons"][0].startswith("declared compatible")
    b = ranked(desired, actual, Ref.parse("t1/B_CLIENT"))
    assert [e["provider"] for e in b] == ["p2/S", "p4/S", "p3/S"]  # p1 has no room
