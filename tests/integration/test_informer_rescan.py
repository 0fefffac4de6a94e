"""A model-change event that names a capability rescans only its wire list, and the
informer then reports what a whole scan of the server would; an event that names nothing
scans the whole server."""

from __future__ import annotations

import asyncio

from tests.integration.sdk_cell import gripper_server, robot_server
from tests.waits import eventually
from wired.actor import Wire
from wired.model.cell import Server
from wired.model.interpret import interpret
from wired.opcua import Discoverer
from wired.opcua.informer import Informer, Scanned
from wired.opcua.settings import ConnectionSettings


async def whole(url: str) -> Server:
    """The server as a whole scan on a session of its own sees it (requests aside)."""
    return interpret(await Discoverer().scan(url)).server.model_copy(update={"requests": 0})


async def test_an_event_naming_a_capability_rescans_its_wires_only() -> None:
    """Wires set and cleared behind the informer's back are each announced by an event
    naming the capability: each is seen by a targeted rescan of a few requests, and the
    server it reports equals a whole scan's; an event naming nothing, or one that comes
    with the resync, scans it whole. Each scan says why: a new session, then events."""
    async with gripper_server() as gripper, robot_server() as robot:
        endpoints = {"robot": robot.url, "gripper": gripper.url}
        seen: dict[str, Server] = {}
        costs: dict[str, list[int]] = {"robot": [], "gripper": []}
        causes: dict[str, list[str]] = {"robot": [], "gripper": []}

        def on_server(name: str, server: Server, scanned: Scanned) -> None:
            seen[name] = server
            costs[name].append(scanned.requests)
            causes[name].append(scanned.cause)

        informer = Informer(on_server=on_server)
        informer.follow(
            endpoints,
            settings={n: ConnectionSettings() for n in endpoints},
            timeouts={n: 5.0 for n in endpoints},
        )
        running = asyncio.create_task(informer.run())
        try:
            await eventually(
                lambda: all(s.reachable for s in seen.values()) and len(seen) == 2,
                within=20,
                what="both servers scanned",
            )
            assert causes == {"robot": ["session"], "gripper": ["session"]}
            wire = Wire("GripServer", gripper.url, gripper.capability.node_id, "")
            for change in ("set", "clear"):
                rescans, scans = informer.rescans, len(costs["robot"])
                if change == "set":
                    await robot.host.set_wiring("GripperClient", wire)
                else:
                    await robot.host.clear_wiring("GripperClient")
                expected = await whole(robot.url)

                def reported(expected: Server = expected) -> bool:
                    return seen["robot"].model_copy(update={"requests": 0}) == expected

                await eventually(
                    reported,
                    within=10,
                    what=f"the robot reported as a whole scan sees it after the {change}",
                    seen=lambda: seen["robot"],
                )
                assert informer.rescans > rescans, change
                assert max(costs["robot"][scans:]) <= 4, change  # not the whole server
                assert set(causes["robot"][scans:]) == {"event"}, change
            rescans, scans = informer.rescans, len(costs["robot"])
            informer.announced("robot")  # an event that names no node
            await eventually(
                lambda: len(costs["robot"]) > scans, within=10, what="the robot scanned again"
            )
            assert informer.rescans == rescans
            assert seen["robot"].model_copy(update={"requests": 0}) == await whole(robot.url)
            scans = len(costs["robot"])
            informer.invalidate(every=True)  # the resync, and an event naming a capability
            informer.announced("robot", [robot.gripper_client.node_id])
            await eventually(
                lambda: len(costs["robot"]) > scans, within=10, what="the robot resynced"
            )
            assert informer.rescans == rescans  # the resync's scan is whole
            assert causes["robot"][scans:] == ["event"]  # counted under the stronger cause
            await eventually(
                lambda: causes["gripper"] == ["session", "resync"],
                within=10,
                what="the gripper scanned by the resync",
                seen=lambda: causes["gripper"],
            )
        finally:
            informer.stop()
            await asyncio.wait_for(running, 10)
