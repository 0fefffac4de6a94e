"""The secured variant of the simulated cell: each machine's certificate, trust list, users.

    pki = create_pki(tmp / "pki", cell_names(topology))        # or `wired certs`
    async with start_cell(security=CellSecurity(pki, users=directory)) as cell: ...

Every machine then offers only SignAndEncrypt endpoints (Basic256Sha256 and the Aes
policies), admits only clients whose certificate the PKI's CA signed, checks remote ends
through a secured internal wiring client with its own certificate, and, with ``users``,
lets only the wiring role rewire.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from wired.actor import UserDirectory
from wired.actor.pki import Pki
from wired.actor.remote import ClientSetup
from wired.actor.security import wiring_client_setup


@dataclass(frozen=True, slots=True)
class MachineSecurity:
    """What one machine's server and internal wiring client are secured with."""

    certificate: Path
    private_key: Path
    trust: tuple[Path, ...]
    users: UserDirectory | None

    def client_setup(self, timeout: float) -> ClientSetup:
        """The internal wiring client's setup: the machine's own certificate, SignAndEncrypt."""
        return wiring_client_setup(
            certificate=self.certificate,
            private_key=self.private_key,
            trust=self.trust,
            timeout=timeout,
        )


@dataclass(frozen=True, slots=True)
class CellSecurity:
    """A PKI with a certificate per machine id (``create_pki`` names), and optional users."""

    pki: Pki
    users: UserDirectory | None = None

    def machine(self, machine_id: str) -> MachineSecurity:
        """The security of one machine; its certificate must exist in the PKI."""
        identity = self.pki.identity(machine_id)
        if not identity.certificate.is_file():
            raise FileNotFoundError(f"no certificate for {machine_id} in {self.pki.root}")
        return MachineSecurity(
            identity.certificate, identity.private_key, (self.pki.trust_dir,), self.users
        )
