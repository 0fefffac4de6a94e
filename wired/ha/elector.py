"""Leader election on etcd, with fencing: only the leader calls Wiring endpoints.

Every daemon of a spec campaigns for one key, ``<prefix>/<metadata.name>/leader``, holding
its member name and attached to its own lease (``--ha-lease``, 5 s by default). The first
to create the key (a transaction: "if the key's create revision is 0, put it") leads; the
others keep their lease alive and try again every tick (a fifth of the lease). When the
leader dies its lease expires and the key goes with it: a standby takes over within the
lease plus one tick, plus up to half a second (etcd looks for expired leases every 500 ms).

Fencing, in three layers, so that two daemons never call at once:

* **Valid until.** The leader counts itself leader only until half the lease after the
  *sending* of its last successful renewal (etcd expires the lease a whole lease after
  *receiving* it). A leader that cannot renew (etcd down, partitioned, or the process
  paused) stops calling with half a lease to spare, before any standby can win the key.
  Once that time passes it steps down for good and campaigns afresh with a new lease.
* **Checked before every call.** ``confirm`` runs a transaction comparing the key's create
  revision with the one this leader created: a key that expired and was created again by
  someone else, even during a pause this process did not notice, fails the comparison.
  The local time is checked again after the answer, and once more (``leads``, through the
  coordinator's ``fence``) right before the call's bytes leave, on every attempt.
* **Writes fenced the same way.** What the leader keeps in etcd (``wired.ha.memory``) is
  written in a transaction with the same comparison: a deposed leader cannot overwrite it.

What is left: a process paused *between* the last check and the send leaves the call in
flight when it resumes (a few microseconds of pure Python between the two; the OPC UA
servers know nothing of etcd, so there is no server-side token to refuse it). The half
lease of margin covers pauses up to that length within the check itself.

Time is the monotonic clock, injected for tests; nothing here sleeps without a stop event.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from structlog.typing import FilteringBoundLogger

from wired.ha.etcd import EtcdClient, EtcdUnavailable, created_at, kvs_of, put, range_of

_SAME = "\0same"
"""``_set``: the leader stays as it was (no member name holds a NUL)."""

TICKS_PER_LEASE = 5
"""Renewals and campaign attempts per lease: one lost renewal costs no leadership."""


@dataclass(frozen=True, slots=True)
class HaSettings:
    """``--ha-*``: where etcd is and who this member is."""

    endpoints: tuple[str, ...]
    member: str
    """This daemon's name among the members (default: the host name)."""
    lease: float = 5.0
    """Seconds of the lease: a dead leader is replaced within this plus a fifth of it.
    Five seconds rides out a busy edge box; shorter makes takeovers quicker and renewals
    more frequent."""
    prefix: str = "/wired"
    """Every key of wired in etcd starts with this, then the spec's ``metadata.name``."""
    ca_file: Path | None = None
    """``--ha-etcd-ca``: the CA that signed the etcd members' certificates (None: the
    system's CA store)."""
    cert_file: Path | None = None
    """``--ha-etcd-cert``: this member's client certificate for etcd (``--client-cert-auth``)."""
    key_file: Path | None = None
    """``--ha-etcd-key``: the private key of ``cert_file``."""

    @property
    def tls(self) -> bool:
        """Whether any TLS setting is given (``https://`` endpoints work without one too)."""
        return any(f is not None for f in (self.ca_file, self.cert_file, self.key_file))


@dataclass(frozen=True, slots=True)
class Leadership:
    """What this member knows of the leadership now."""

    leading: bool
    leader: str | None
    """The member holding the key (None: none, or etcd cannot be asked)."""
    coordination_up: bool
    reason: str
    """CamelCase: Elected, Standby, EtcdUnreachable, LeaseLost."""


class Elector:
    """Campaigns, renews and fences; tells ``on_change`` of every change of leadership."""

    def __init__(
        self,
        *,
        client: EtcdClient,
        settings: HaSettings,
        spec: Callable[[], str],
        log: FilteringBoundLogger,
        on_change: Callable[[Leadership], None] = lambda leadership: None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.client = client
        self.settings = settings
        self._spec = spec
        self._log = log
        self._on_change = on_change
        self._clock = clock
        self._lease: int | None = None
        self._renewed_at = 0.0
        """When the last successful grant or renewal of the lease was sent."""
        self._revision = 0
        """The create revision of our key while we lead (0: not leading)."""
        self._key = ""
        self.state = Leadership(False, None, False, "Starting")
        self.members: tuple[str, ...] = ()
        """Every member campaigning for the spec, as last read (each on its own lease)."""
        self._registered: int | None = None
        """The lease our member key is on."""
        self._stop = asyncio.Event()

    @property
    def ttl(self) -> int:
        """The lease in whole seconds (etcd's unit), at least 2."""
        return max(2, round(self.settings.lease))

    def key(self) -> str:
        """The leader key of the spec in force."""
        return f"{self.settings.prefix}/{self._spec()}/leader"

    @property
    def revision(self) -> int:
        """The create revision of the key we hold (0: we do not lead)."""
        return self._revision

    def valid_until(self) -> float:
        """Until when (monotonic) this member may call, if it leads."""
        return self._renewed_at + self.ttl / 2

    def leads(self) -> bool:
        """This member leads and its lease is surely alive (the cheap, local check)."""
        return self._revision != 0 and self._clock() < self.valid_until()

    async def confirm(self) -> str | None:
        """None when a call may be made now; else the reason (CamelCase) it may not."""
        if not self.leads():
            return self.state.reason if not self.state.leading else "LeaseRunningOut"
        try:
            held, _ = await self.client.txn([created_at(self._key, self._revision)], [])
        except EtcdUnavailable:
            self._set(coordination_up=False)
            return "EtcdUnreachable"
        if not held:
            self._step_down("LeaseLost", "another member holds the key now")
            return "LeaseLost"
        if not self.leads():
            return "LeaseRunningOut"
        return None

    def stop(self) -> None:
        """End ``run``."""
        self._stop.set()

    async def run(self) -> None:
        """Renew and campaign until ``stop``; then resign (revoke the lease)."""
        tick = self.ttl / TICKS_PER_LEASE
        try:
            while not self._stop.is_set():
                await self._round()
                try:
                    async with asyncio.timeout(tick):
                        await self._stop.wait()
                except TimeoutError:
                    pass
        finally:
            await self._resign()

    async def _round(self) -> None:
        if self._revision and self._clock() >= self.valid_until():
            self._step_down("LeaseLost", "no renewal for half the lease")
        try:
            await self._renew()
            await self._roll_call()
            if not self._revision:
                await self._campaign()
            else:
                self._set(coordination_up=True)
        except EtcdUnavailable as exc:
            if self.state.coordination_up or self.state.reason == "Starting":
                self._log.warning(
                    "ha.etcd_unreachable",
                    key="ha",
                    error=str(exc)[:300],
                    consequence="no wiring calls until etcd answers and this member leads",
                )
            self._set(
                coordination_up=False,
                leader=None if not self._revision else self.settings.member,
                reason="EtcdUnreachable" if not self._revision else self.state.reason,
            )

    @property
    def lease(self) -> int | None:
        """This member's lease now (None: none granted yet); keys on it go with the member."""
        return self._lease

    async def _renew(self) -> None:
        sent = self._clock()
        if self._lease is None:
            self._lease = await self.client.grant(self.ttl)
            self._renewed_at = sent
            return
        remaining = await self.client.keepalive(self._lease)
        if remaining <= 0:  # it expired on the server: we were paused or cut off too long
            self._lease = None
            if self._revision:
                self._step_down("LeaseLost", "the lease expired in etcd")
            await self._renew()
            return
        self._renewed_at = sent

    async def _roll_call(self) -> None:
        """Keep our member key on our lease, and read everyone's (``/status`` lists them)."""
        assert self._lease is not None
        members = f"{self.settings.prefix}/{self._spec()}/members/"
        if self._registered != self._lease:
            await self.client.put(
                members + self.settings.member, self.settings.member, lease=self._lease
            )
            self._registered = self._lease
        self.members = tuple(
            sorted(kv.key.removeprefix(members) for kv in await self.client.prefixed(members))
        )

    async def _campaign(self) -> None:
        assert self._lease is not None
        key = self.key()
        won, responses = await self.client.txn(
            [created_at(key, 0)],
            [put(key, self.settings.member, lease=self._lease)],
            [range_of(key)],
        )
        if won:
            self._key = key
            self._revision = int(responses[0]["response_put"]["header"]["revision"])
            self._log.info("ha.elected", key="ha", member=self.settings.member, lease=self.ttl)
            self._set(
                leading=True, leader=self.settings.member, coordination_up=True, reason="Elected"
            )
            return
        holders = kvs_of(responses[0]) if responses else []
        holder = holders[0].value.decode("utf-8", "replace") if holders else None
        self._set(leading=False, leader=holder, coordination_up=True, reason="Standby")

    def _step_down(self, reason: str, why: str) -> None:
        if not self._revision:
            return
        self._revision = 0
        self._lease = None  # a fresh lease for the next campaign; the old one expires alone
        self._log.warning(
            "ha.stepped_down", key="ha", member=self.settings.member, reason=reason, why=why
        )
        self._set(leading=False, leader=None, reason=reason)

    async def _resign(self) -> None:
        lease, self._lease, self._revision = self._lease, None, 0
        if lease is not None:
            with contextlib.suppress(EtcdUnavailable):
                await self.client.revoke(lease)  # the standby takes over now, not in a lease
        self._set(leading=False, leader=None, reason="Stopped")

    def _set(
        self,
        *,
        leading: bool | None = None,
        leader: str | None = _SAME,
        coordination_up: bool | None = None,
        reason: str | None = None,
    ) -> None:
        old = self.state
        new = Leadership(
            leading=old.leading if leading is None else leading,
            leader=old.leader if leader == _SAME else leader,
            coordination_up=old.coordination_up if coordination_up is None else coordination_up,
            reason=old.reason if reason is None else reason,
        )
        if new != old:
            self.state = new
            self._on_change(new)
