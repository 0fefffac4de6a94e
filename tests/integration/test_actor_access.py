"""Only users holding the wiring role may rewire an actor whose server authenticates users."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import Robot, call, gripper_server, listed_wires, robot_server
from wired.actor import Account, UserDirectory, hash_password
from wired.contract import WIRING_ROLE

DIRECTORY = UserDirectory(
    [
        Account("alice", hash_password("alice-secret"), frozenset({WIRING_ROLE})),
        Account("bob", hash_password("bob-secret"), frozenset({"Operator"})),
    ]
)


@asynccontextmanager
async def session(
    url: str, user: str | None = None, password: str | None = None
) -> AsyncIterator[Client]:
    client = Client(url)
    if user is not None:
        client.set_user(user)
        client.set_password(password or "")
    async with client:
        yield client


async def _set(client: Client, robot: Robot, url: str, node_id: str) -> ua.CallMethodResult:
    return await call(
        client, robot.wiring, "SetWiring", "GripperClient", "GripServer", url, node_id, ""
    )


async def test_wiring_role_may_rewire() -> None:
    """A user holding the wiring role gets Good from SetWiring."""
    async with (
        gripper_server() as gripper,
        robot_server(users=DIRECTORY) as robot,
        session(robot.url, "alice", "alice-secret") as client,
    ):
        result = await _set(client, robot, gripper.url, gripper.capability.node_id)
        assert result.StatusCode.is_good()
        assert len(await listed_wires(client, robot.gripper_client.node_id)) == 1


@pytest.mark.parametrize("who", ["anonymous", "bob"])
async def test_others_are_refused_with_access_denied(who: str) -> None:
    """Anonymous users and users lacking the wiring role get BadUserAccessDenied."""
    async with gripper_server() as gripper, robot_server(users=DIRECTORY) as robot:
        credentials = ("bob", "bob-secret") if who == "bob" else (None, None)
        async with session(robot.url, *credentials) as client:
            with pytest.raises(ua.UaStatusCodeError) as refused:
                await _set(client, robot, gripper.url, gripper.capability.node_id)
            assert refused.value.code == ua.StatusCodes.BadUserAccessDenied
            # Reading is still allowed, and shows that nothing was wired.
            assert await listed_wires(client, robot.gripper_client.node_id) == []
        assert robot.gripper_client.wires == {}


async def test_wrong_password_gets_no_session() -> None:
    """A wrong password is refused at session activation."""
    async with robot_server(users=DIRECTORY) as robot:
        with pytest.raises(ua.UaStatusCodeError):
            async with session(robot.url, "alice", "guess"):
                pass


async def test_clear_wiring_is_guarded_too() -> None:
    """ClearWiring by a user without the wiring role is refused and the wire stays."""
    async with gripper_server() as gripper, robot_server(users=DIRECTORY) as robot:
        async with session(robot.url, "alice", "alice-secret") as admin:
            assert (
                await _set(admin, robot, gripper.url, gripper.capability.node_id)
            ).StatusCode.is_good()
        async with session(robot.url, "bob", "bob-secret") as client:
            with pytest.raises(ua.UaStatusCodeError) as refused:
                await call(client, robot.wiring, "ClearWiring", "GripperClient", "", "")
            assert refused.value.code == ua.StatusCodes.BadUserAccessDenied
        assert len(robot.gripper_client.wires) == 1


def test_password_hashes_verify_only_the_right_password() -> None:
    """hash_password output verifies its password and nothing else, and hides the password."""
    from wired.actor.access import verify_password

    stored = hash_password("s3cret")
    assert "s3cret" not in stored
    assert verify_password("s3cret", stored)
    assert not verify_password("s3cret!", stored)
    assert not verify_password("s3cret", "md5$00$00")
