"""The wiring delay: an actor's Wiring calls answer late or hang, the rest of its server not."""

from __future__ import annotations

import asyncio

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import (
    Gripper,
    Robot,
    gripper_server,
    listed_wires,
    robot_server,
    status_name,
    wire_gripper,
)
from wired.actor import stop_server

#: Long enough that a Read taking as long would be a failure, short enough for a test.
DELAY = 1.0


async def read_fast(client: Client, robot: Robot) -> float:
    """Read the browse name of the robot's GripperClient capability; seconds it took."""
    loop = asyncio.get_running_loop()
    started = loop.time()
    node = client.get_node(robot.gripper_client.node_id)
    assert (await node.read_browse_name()).Name == "GripperClient"
    return loop.time() - started


def start_wiring(client: Client, robot: Robot, gripper: Gripper) -> asyncio.Task[str]:
    """SetWiring of the robot's GripperClient, in flight; its status code's name when done."""

    async def wiring() -> str:
        return status_name(await wire_gripper(client, robot, gripper))

    return asyncio.create_task(wiring())


async def test_a_slowed_set_wiring_answers_after_the_delay_while_a_read_answers_at_once() -> None:
    """SetWiring answers DELAY late; a Read on another connection to that server does not wait."""
    async with (
        gripper_server() as gripper,
        robot_server() as robot,
        Client(robot.url) as caller,
        Client(robot.url) as reader,
    ):
        delay = robot.host.wiring_delay
        delay.set(DELAY)
        loop = asyncio.get_running_loop()
        started = loop.time()
        wiring = start_wiring(caller, robot, gripper)
        await delay.entered.wait()
        assert await read_fast(reader, robot) < DELAY / 4
        assert delay.held == 1
        assert not wiring.done()
        assert await wiring == "Good"
        assert loop.time() - started >= DELAY
        assert delay.held == 0
        assert len(await listed_wires(reader, robot.gripper_client.node_id)) == 1


async def test_a_hung_call_answers_only_after_the_hang_is_lifted() -> None:
    """With the delay None, SetWiring changes nothing and answers only once the delay is 0."""
    async with (
        gripper_server() as gripper,
        robot_server() as robot,
        Client(robot.url) as caller,
        Client(robot.url) as reader,
    ):
        delay = robot.host.wiring_delay
        delay.set(None)
        wiring = start_wiring(caller, robot, gripper)
        await delay.entered.wait()
        assert await listed_wires(reader, robot.gripper_client.node_id) == []
        assert not wiring.done()
        assert list(robot.host.calls) == []
        delay.set(0)
        async with asyncio.timeout(2):
            assert await wiring == "Good"
        assert len(await listed_wires(reader, robot.gripper_client.node_id)) == 1
        assert [r.outcome for r in robot.host.calls] == ["Good"]


async def test_a_read_on_the_connection_of_a_hung_call_waits_behind_it() -> None:
    """asyncua serves one connection in order: a Read sent after a hung call waits for it."""
    async with (
        gripper_server() as gripper,
        robot_server() as robot,
        Client(robot.url) as caller,
        Client(robot.url) as reader,
    ):
        delay = robot.host.wiring_delay
        delay.set(None)
        wiring = start_wiring(caller, robot, gripper)
        await delay.entered.wait()
        behind = asyncio.create_task(read_fast(caller, robot))
        await read_fast(reader, robot)
        await read_fast(reader, robot)
        assert not behind.done()
        delay.set(0)
        async with asyncio.timeout(2):
            assert await wiring == "Good"
            await behind


async def test_stopping_the_host_answers_a_hung_call_bad_shutdown() -> None:
    """ActorHost.stop answers a hung ClearWiring BadShutdown; the server then stops at once."""
    async with asyncio.timeout(10):
        async with (
            gripper_server() as gripper,
            robot_server() as robot,
            Client(robot.url) as caller,
        ):
            delay = robot.host.wiring_delay
            delay.set(None)
            clearing = asyncio.create_task(caller.uaclient.call([clear_request(robot, gripper)]))
            await delay.entered.wait()
            await robot.host.stop()
            [result] = await clearing
            assert result.StatusCode.value == ua.StatusCodes.BadShutdown
            assert [(r.method, r.outcome) for r in robot.host.calls] == [
                ("ClearWiring", "BadShutdown")
            ]
            assert delay.held == 0


async def test_the_server_stops_cleanly_with_a_call_hung() -> None:
    """Stopping the host, then its server, while a SetWiring hangs answers it BadShutdown."""
    async with gripper_server() as gripper, asyncio.timeout(10):
        async with robot_server() as robot:
            client = Client(robot.url, timeout=5)
            await client.connect()
            robot.host.wiring_delay.set(None)
            wiring = start_wiring(client, robot, gripper)
            await robot.host.wiring_delay.entered.wait()
        async with asyncio.timeout(1):  # well before the client's own timeout
            assert await wiring == "BadShutdown"
        assert robot.host.wiring_delay.held == 0
        client.disconnect_socket()


async def test_a_server_stopped_under_a_hung_call_ends_it() -> None:
    """A server stopped without its host's stop still ends a hung call: none is left held."""
    async with gripper_server() as gripper, asyncio.timeout(10):
        async with robot_server() as robot:
            client = Client(robot.url, timeout=5)
            await client.connect()
            robot.host.wiring_delay.set(None)
            wiring = start_wiring(client, robot, gripper)
            await robot.host.wiring_delay.entered.wait()
            await stop_server(robot.server)
            async with asyncio.timeout(1):  # well before the client's own timeout
                with pytest.raises(ConnectionError):
                    await wiring
            assert robot.host.wiring_delay.held == 0
        client.disconnect_socket()


def clear_request(robot: Robot, gripper: Gripper) -> ua.CallMethodRequest:
    """ClearWiring of the robot's GripperClient wire to the gripper."""
    request = ua.CallMethodRequest()
    request.ObjectId = ua.NodeId.from_string(robot.wiring.node_id)
    request.MethodId = ua.NodeId.from_string(f"{robot.wiring.node_id}/ClearWiring")
    args = ("GripperClient", gripper.url, gripper.capability.node_id)
    request.InputArguments = [ua.Variant(arg, ua.VariantType.String) for arg in args]
    return request
