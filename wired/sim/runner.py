"""One machine's OPC UA life: its server, SDK host, proxy and work task; stop and restart.

``ServerFactory`` serialises ``new_server`` within a process: with more concurrent calls
than the default thread pool has workers, the SDK's address-space cache lock deadlocks
(every worker blocks in ``flock`` while the holder waits for a worker). One factory per
process (per event loop) is the workaround.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from urllib.parse import urlsplit

from asyncua import Server

from wired.actor import (
    ActorHost,
    StoreIssue,
    WiringDelay,
    endpoint_url,
    new_server,
    stop_server,
)
from wired.actor.calls import CallRecord
from wired.actor.host import STORE_FILE
from wired.sim.machine import Machine
from wired.sim.protocol import SYNC, SYNC_V2
from wired.sim.proxy import LatencyProxy
from wired.sim.registration import Registrar, Registration
from wired.sim.security import MachineSecurity
from wired.sim.tasks import cancel_and_wait

log = logging.getLogger(__name__)


class ServerFactory:
    """Makes initialised asyncua servers, one at a time."""

    def __init__(self) -> None:
        self._lock = asyncio.Lock()

    async def new(
        self, *, name: str, host: str, port: int, security: MachineSecurity | None = None
    ) -> Server:
        """An initialised (not started) server on ``host:port``, secured if asked."""
        async with self._lock:
            if security is None:
                return await new_server(name=name, host=host, port=port)
            return await new_server(
                name=name,
                host=host,
                port=port,
                certificate=security.certificate,
                private_key=security.private_key,
                trust=security.trust,
            )


class Runner:
    """Starts and stops one machine; its public endpoint survives restarts."""

    def __init__(
        self,
        machine: Machine,
        *,
        host: str,
        port: int,
        state_dir: Path,
        proxy: bool,
        factory: ServerFactory,
        check_timeout: float,
        security: MachineSecurity | None = None,
        registrar: Registrar | None = None,
    ) -> None:
        """``registrar``: the discovery servers the machine registers with while it runs."""
        self.machine = machine
        self.registrar = registrar
        self.security = security
        self.host = host
        self.port = port
        """The public port: the proxy's, or the server's without a proxy (0: not yet bound)."""
        self.state_dir = state_dir
        self.proxy = LatencyProxy(host=host, port=port) if proxy else None
        self.factory = factory
        self.check_timeout = check_timeout
        self.wiring_delay = WiringDelay()
        """How late the machine's Wiring calls answer: one setting across its restarts."""
        self.server: Server | None = None
        self.sdk: ActorHost | None = None
        self.issues: tuple[StoreIssue, ...] = ()
        self._task: asyncio.Task[None] | None = None
        self._registration: asyncio.Task[None] | None = None
        self._group: asyncio.TaskGroup | None = None
        self._past_calls: list[CallRecord] = []

    @property
    def running(self) -> bool:
        """Whether the machine is switched on."""
        return self.server is not None

    @property
    def calls(self) -> list[CallRecord]:
        """Every Wiring call this machine received, across its restarts, oldest first."""
        return [*self._past_calls, *(self.sdk.calls if self.sdk is not None else ())]

    @property
    def endpoint(self) -> str:
        """The opc.tcp URL clients use (the same before and after a restart)."""
        return f"opc.tcp://{self.host}:{self.port}"

    async def start(self, group: asyncio.TaskGroup) -> None:
        """Build a fresh server for the machine, start it, restore its wirings, run it."""
        if self.server is not None:
            raise RuntimeError(f"{self.machine.id} is already running")
        self._group = group
        server_port = 0 if self.proxy is not None else self.port
        secured = self.security
        server = await self.factory.new(
            name=self.machine.id, host=self.host, port=server_port, security=secured
        )
        sdk = await ActorHost.attach(
            server,
            state_dir=self.state_dir,
            definitions=[SYNC, SYNC_V2],
            check_timeout=self.check_timeout,
            users=secured.users if secured else None,
            client_setup=secured.client_setup(self.check_timeout) if secured else None,
            wiring_delay=self.wiring_delay,
        )
        if secured is not None:
            self.machine.client_setup = secured.client_setup(self.check_timeout)
        await self.machine.build(server, sdk)
        await server.start()
        try:
            bound = _port(endpoint_url(server, self.host))
            self.port = await self.proxy.start(bound) if self.proxy is not None else bound
            self.server, self.sdk = server, sdk
            self.issues = await sdk.start()
        except BaseException:
            await self._shutdown(server, sdk)
            raise
        self._task = group.create_task(self.machine.run(), name=self.machine.id)
        if self.registrar is not None:
            about = Registration(server.get_application_uri(), self.machine.id, self.endpoint)
            accepted = await self.registrar.once(about)  # listed before start returns
            self._registration = group.create_task(
                self.registrar.keep(about, accepted=accepted),
                name=f"{self.machine.id} registration",
            )

    async def move(self) -> None:
        """Switch the machine off and on again at a new port (a replaced box, a new
        lease): clients that knew the old endpoint find it only through discovery."""
        group = self._group
        assert group is not None, f"{self.machine.id} has not been started"
        await self.stop()
        self.port = 0
        if self.proxy is not None:
            self.proxy.port = 0
        await self.start(group)

    async def stop(self, *, forget_wirings: bool = False) -> None:
        """Switch the machine off (its pallets stay); optionally delete its stored wirings."""
        registration, self._registration = self._registration, None
        if registration is not None:  # unregistered first: no client is sent to a dead port
            await cancel_and_wait(registration)
        task, self._task = self._task, None
        if task is not None:
            await cancel_and_wait(task)
        server, sdk = self.server, self.sdk
        self.server, self.sdk = None, None
        if server is not None and sdk is not None:
            self._past_calls.extend(sdk.calls)
            await self.machine.switched_off()
            await self._shutdown(server, sdk)
        if forget_wirings:
            (self.state_dir / STORE_FILE).unlink(missing_ok=True)

    async def _shutdown(self, server: Server, sdk: ActorHost) -> None:
        if self.proxy is not None:
            await self.proxy.stop()
        await sdk.stop()
        await stop_server(server)

    def set_latency(self, seconds: float) -> None:
        """Delay every response of this machine by ``seconds`` (needs the proxy)."""
        if self.proxy is None:
            raise RuntimeError(f"{self.machine.id} runs without a proxy: no latency injection")
        self.proxy.latency = seconds


def _port(url: str) -> int:
    port = urlsplit(url).port
    if port is None:
        raise RuntimeError(f"{url} has no port")
    return port
