"""How wired reaches each server: connection settings (security, user) and discovery limits.

``ConnectionSettings`` holds only *references* to secrets: a certificate and key by path,
a password by ``env:NAME`` or ``file:PATH``. The password is resolved at connect time and
never stored, printed or logged.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

STANDARD_SKIPPED = frozenset({"i=2253", "i=86", "i=87"})
"""The standard namespace's Server object, Types and Views folders: never wiring."""


class SettingsError(ValueError):
    """A connection setting cannot be used (an unknown password reference, a missing file)."""


@dataclass(frozen=True, slots=True)
class ConnectionSettings:
    """Security and user for the sessions to one server (default: anonymous, no security).

    ``security``: asyncua's ``Policy,Mode`` string, e.g. ``Basic256Sha256,SignAndEncrypt``;
    ``certificate``/``private_key``: the client's own, required with a security policy;
    ``server_certificate``: pin the server's certificate (optional);
    ``username`` with ``password_ref``: ``env:NAME`` (an environment variable) or
    ``file:PATH`` (the first line of a file readable by wired only).
    """

    security: str | None = None
    certificate: Path | None = None
    private_key: Path | None = None
    server_certificate: Path | None = None
    trust_list: Path | None = None
    """A folder of trusted CA or server certificates: servers presenting others are refused."""
    username: str | None = None
    password_ref: str | None = None

    def security_string(self) -> str | None:
        """asyncua's ``Policy,Mode,cert,key[,server_cert]`` string, or None without security."""
        if not self.security:
            return None
        if self.certificate is None or self.private_key is None:
            raise SettingsError(
                f"security {self.security!r} needs a client certificate and private key"
            )
        parts = [self.security, str(self.certificate), str(self.private_key)]
        if self.server_certificate is not None:
            parts.append(str(self.server_certificate))
        return ",".join(parts)

    def password(self) -> str | None:
        """The password the reference points at (None without one); SettingsError if unusable."""
        return resolve_password(self.password_ref) if self.password_ref else None


def resolve_password(reference: str) -> str:
    """The secret behind ``env:NAME`` or ``file:PATH``; the error names the reference only."""
    scheme, _, target = reference.partition(":")
    if scheme == "env" and target:
        value = os.environ.get(target)
        if value is None:
            raise SettingsError(f"password reference {reference!r}: the variable is not set")
        return value
    if scheme == "file" and target:
        try:
            lines = Path(target).read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise SettingsError(
                f"password reference {reference!r}: {exc.strerror or exc}"
            ) from None
        return lines[0] if lines else ""
    raise SettingsError(f"password reference {reference!r} is neither env:NAME nor file:PATH")


@dataclass(frozen=True, slots=True)
class DiscoveryOptions:
    """Bounds of one discovery run. Times are in seconds."""

    timeout: float = 10.0
    """Per server, for connecting, browsing and reading together: a slow server is reported
    unreachable instead of holding up the cell."""
    concurrency: int = 32
    """Servers scanned at once: bounds sockets and memory on the discovering host."""
    max_nodes: int = 50_000
    """Nodes recorded per server before the browse stops with a node_limit_reached finding;
    a guard against a server with a cyclic or absurdly large address space."""
    max_references_per_node: int = 0
    """Asked of the server per node and answer (0: the server decides); larger folders come
    back in pieces through BrowseNext."""
    skipped: frozenset[str] = field(default=STANDARD_SKIPPED)
    """NodeIds whose subtrees are never browsed."""
