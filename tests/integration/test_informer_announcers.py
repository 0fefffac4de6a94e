"""A server proves it announces its wiring changes by the model-change event that follows
a call of ours; the resync then leaves it alone while it is seen otherwise."""

from __future__ import annotations

import asyncio
from dataclasses import replace

from tests.integration.sdk_cell import gripper_server, robot_server
from tests.waits import eventually
from wired.model.actual import actual_from_cell
from wired.model.addressing import normalise_endpoint
from wired.model.cell import Server, scanned_cell
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import Op, plan
from wired.opcua.informer import EVENT_GRACE, Informer, Scanned
from wired.opcua.settings import ConnectionSettings


async def test_the_event_after_a_call_makes_its_server_an_announcer() -> None:
    """Robot and gripper are scanned; neither has proven anything yet, and the gripper (no
    Wiring endpoint) counts as one wired cannot rewire. Once the robot is
    wired to the gripper by calls of ours, every server a call was made on announces the
    change by a model-change event and counts as an announcer, and no other does; a call
    on an announcer is then followed by a single scan, made when its event comes."""
    async with gripper_server() as gripper, robot_server() as robot:
        endpoints = {"robot": robot.url, "gripper": gripper.url}
        seen: dict[str, Server] = {}
        scans: dict[str, int] = {}
        both = asyncio.Event()

        def on_server(name: str, server: Server, scanned: Scanned) -> None:
            seen[name] = server
            scans[name] = scans.get(name, 0) + 1
            if len(seen) == 2 and all(s.reachable for s in seen.values()):
                both.set()

        informer = Informer(on_server=on_server)
        informer.follow(
            endpoints,
            settings={n: ConnectionSettings() for n in endpoints},
            timeouts={n: 2.0 for n in endpoints},
        )
        running = asyncio.create_task(informer.run())
        try:
            await asyncio.wait_for(both.wait(), 20)
            assert informer.announcers == set()
            assert informer.fixed == {"gripper"}  # no Wiring endpoint: wired cannot rewire it
            desired = Desired(
                endpoints={n: normalise_endpoint(u) for n, u in endpoints.items()},
                wires=(DesiredWire(Ref("robot", "GripperClient"), Ref("gripper", "GripServer")),),
            )
            cell = scanned_cell(tuple(seen[n] for n in endpoints))
            actions = plan(desired, actual_from_cell(cell, desired)).actions
            assert actions
            called = set()
            for action in actions:
                outcome = await informer.execute(action)
                assert outcome.ok, outcome
                called.add(action.target.server)
            assert "robot" in called
            await eventually(
                lambda: called <= informer.announcers,
                within=10,
                what="the servers called announced their change",
                seen=lambda: informer.announcers,
            )
            assert informer.announcers == called
            # A call on an announcer is followed by one scan (when its event comes), not by
            # one for the call and another for its event.
            await asyncio.sleep(2 * EVENT_GRACE)  # let every scan of the calls above land
            before = scans["robot"]
            clear = next(a for a in actions if a.target.server == "robot")
            unwire = replace(clear, op=Op.CLEAR, remote=None)
            assert (await informer.execute(unwire)).ok
            await eventually(
                lambda: scans["robot"] > before, within=5, what="the robot scanned after the call"
            )
            await asyncio.sleep(2 * EVENT_GRACE)  # a second scan, if any, would land by now
            assert scans["robot"] == before + 1
            assert seen["robot"].actors  # the scan after the event shows the robot unwired
            [robot_actor] = [a for a in seen["robot"].all_actors() if a.wiring is not None]
            [client_cap] = [c for c in robot_actor.capabilities if c.id == "GripperClient"]
            assert client_cap.wires == ()
        finally:
            informer.stop()
            await asyncio.wait_for(running, 10)
