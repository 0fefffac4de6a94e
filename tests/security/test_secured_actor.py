"""A secured actor: SignAndEncrypt only, trusted certificates only, the wiring role only."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from asyncua import Client, ua

from tests.integration.sdk_cell import call, listed_wires
from tests.security.support import (
    listener,
    make_pki,
    raw_session_request,
    secure_client,
    secured_gripper,
    secured_robot,
    setup_of,
)
from wired.actor import Account, UserDirectory, hash_password
from wired.actor.pki import create_pki
from wired.contract import WIRING_ROLE

DIRECTORY = UserDirectory(
    [
        Account("alice", hash_password("alice-secret"), frozenset({WIRING_ROLE})),
        Account("bob", hash_password("bob-secret"), frozenset({"Operator"})),
    ]
)
POLICIES = ("Basic256Sha256", "Aes128Sha256RsaOaep", "Aes256Sha256RsaPss")


async def test_only_sign_and_encrypt_endpoints_are_offered(tmp_path: Path) -> None:
    """A secured server lists Basic256Sha256 and both Aes policies, all SignAndEncrypt."""
    pki = make_pki(tmp_path)
    async with secured_robot(pki) as robot:
        endpoints = await robot.server.get_endpoints()
    policies = {e.SecurityPolicyUri.rsplit("#", 1)[1] for e in endpoints}
    assert policies == {"Basic256Sha256", "Aes128_Sha256_RsaOaep", "Aes256_Sha256_RsaPss"}
    assert {e.SecurityMode for e in endpoints} == {ua.MessageSecurityMode.SignAndEncrypt}


@pytest.mark.parametrize("policy", POLICIES)
async def test_trusted_client_connects_with_each_policy(tmp_path: Path, policy: str) -> None:
    """A client whose certificate the CA signed opens a session with every policy."""
    pki = make_pki(tmp_path)
    async with secured_robot(pki) as robot:
        client = await secure_client(robot.url, pki.identity("daemon"), policy=policy)
        async with client:
            assert client.security_policy.Mode == ua.MessageSecurityMode.SignAndEncrypt
            assert await client.nodes.server_state.read_value() == ua.ServerState.Running


async def test_unsecured_client_finds_no_endpoint(tmp_path: Path) -> None:
    """A plain asyncua client (no security) cannot connect to a secured server."""
    async with secured_robot(make_pki(tmp_path)) as robot:
        with pytest.raises(ua.UaError, match="No matching endpoints"):
            async with Client(robot.url, timeout=5):
                pass


async def test_session_over_unsecured_channel_can_neither_read_nor_rewire(tmp_path: Path) -> None:
    """A client skipping the endpoint check gets a session on a None channel, but no service."""
    pki = make_pki(tmp_path)
    async with secured_robot(pki) as robot:
        client = Client(robot.url, timeout=5)
        await client.connect_socket()
        try:
            await client.send_hello()
            await client.open_secure_channel()
            await client.uaclient.create_session(raw_session_request(robot.url, client))
            token = ua.AnonymousIdentityToken()
            token.PolicyId = "anonymous"
            await client.uaclient.activate_session(
                ua.ActivateSessionParameters(LocaleIds=["en"], UserIdentityToken=token)
            )
            with pytest.raises(ua.UaStatusCodeError) as read:
                await client.nodes.server_state.read_value()
            assert read.value.code == ua.StatusCodes.BadUserAccessDenied
            with pytest.raises(ua.UaStatusCodeError) as rewire:
                await call(client, robot.wiring, "ClearWiring", "GripperClient", "", "")
            assert rewire.value.code == ua.StatusCodes.BadUserAccessDenied
        finally:
            client.disconnect_socket()


async def test_untrusted_certificate_is_refused(tmp_path: Path) -> None:
    """A certificate from another CA is refused with BadCertificateUntrusted."""
    pki = make_pki(tmp_path / "cell")
    stranger = create_pki(tmp_path / "stranger", ["intruder"], client=None).identity("intruder")
    async with secured_robot(pki) as robot:
        client = await secure_client(robot.url, stranger)
        with pytest.raises(ua.UaStatusCodeError) as refused:
            async with client:
                pass
        assert refused.value.code == ua.StatusCodes.BadCertificateUntrusted


@pytest.mark.parametrize("who", ["anonymous", "bob"])
async def test_without_the_wiring_role_set_wiring_is_denied(tmp_path: Path, who: str) -> None:
    """Over SignAndEncrypt, anonymous and a user lacking the wiring role get BadUserAccessDenied."""
    pki = make_pki(tmp_path)
    user, password = ("bob", "bob-secret") if who == "bob" else (None, None)
    async with (
        secured_gripper(pki) as gripper,
        secured_robot(pki, users=DIRECTORY, client_setup=setup_of(pki, "robot")) as robot,
    ):
        daemon = pki.identity("daemon")
        client = await secure_client(robot.url, daemon, user=user, password=password)
        async with client:
            with pytest.raises(ua.UaStatusCodeError) as refused:
                await call(
                    client, robot.wiring, "SetWiring", "GripperClient", "GripServer",
                    gripper.url, gripper.capability.node_id, "",
                )  # fmt: skip
            assert refused.value.code == ua.StatusCodes.BadUserAccessDenied
        assert robot.gripper_client.wires == {}


async def test_wrong_password_gets_no_session(tmp_path: Path) -> None:
    """Over SignAndEncrypt, a wrong password is refused at session activation."""
    pki = make_pki(tmp_path)
    async with secured_robot(pki, users=DIRECTORY) as robot:
        client = await secure_client(robot.url, pki.identity("daemon"), user="alice", password="x")
        with pytest.raises(ua.UaStatusCodeError):
            async with client:
                pass


async def test_wiring_role_rewires_through_the_secured_wiring_client(tmp_path: Path) -> None:
    """The wiring role's SetWiring succeeds: the internal client checks the remote securely."""
    pki = make_pki(tmp_path)
    async with (
        secured_gripper(pki) as gripper,
        secured_robot(pki, users=DIRECTORY, client_setup=setup_of(pki, "robot")) as robot,
    ):
        client = await secure_client(
            robot.url, pki.identity("daemon"), user="alice", password="alice-secret"
        )
        async with client:
            result = await call(
                client, robot.wiring, "SetWiring", "GripperClient", "GripServer",
                gripper.url, gripper.capability.node_id, "",
            )  # fmt: skip
            assert result.StatusCode.is_good(), result.StatusCode
            assert len(await listed_wires(client, robot.gripper_client.node_id)) == 1


async def test_unsecured_wiring_client_cannot_check_a_secured_remote(tmp_path: Path) -> None:
    """Without client_setup the internal client cannot reach a secured remote: refused."""
    pki = make_pki(tmp_path)
    async with secured_gripper(pki) as gripper, secured_robot(pki) as robot:
        client = await secure_client(robot.url, pki.identity("daemon"))
        async with client:
            result = await call(
                client, robot.wiring, "SetWiring", "GripperClient", "GripServer",
                gripper.url, gripper.capability.node_id, "",
            )  # fmt: skip
        assert result.StatusCode.is_bad()
        assert robot.gripper_client.wires == {}


async def test_allow_list_refuses_an_unlisted_endpoint_without_contacting_it(
    tmp_path: Path,
) -> None:
    """SetWiring naming an endpoint outside the allow-list is refused; nobody connects there."""
    pki = make_pki(tmp_path)
    async with (
        listener() as bait,
        secured_gripper(pki) as gripper,
        secured_robot(
            pki, allowed_endpoints=[gripper.url], client_setup=setup_of(pki, "robot")
        ) as robot,
    ):
        client = await secure_client(robot.url, pki.identity("daemon"))
        async with client:
            result = await call(
                client, robot.wiring, "SetWiring", "GripperClient", "GripServer",
                bait.url, gripper.capability.node_id, "",
            )  # fmt: skip
            assert result.StatusCode.is_bad()
            await asyncio.sleep(0.5)
        assert bait.accepted == []
        assert robot.gripper_client.wires == {}


async def test_wired_sim_runs_the_secured_cell_from_the_command_line(tmp_path: Path) -> None:
    """`wired sim --pki DIR --password-file F` starts the secured cell and stops by itself."""
    import subprocess
    import sys

    from wired.actor.pki import create_pki

    names = ["input1", "output1", "plotter1", "plotter2", "plotter3", "plotter4"]
    create_pki(tmp_path / "pki", [*names, "turntable1", "turntable2"])
    (tmp_path / "pw").write_text("pw-1\n")
    wired = str(Path(sys.executable).parent / "wired")
    done = await asyncio.to_thread(
        subprocess.run,
        [
            wired,
            "sim",
            "--ports",
            "ephemeral",
            "--pki",
            str(tmp_path / "pki"),
            "--password-file",
            str(tmp_path / "pw"),
            "--duration",
            "1.5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "8 machines up" in done.stdout
