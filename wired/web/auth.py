"""Who may edit the spec from the page: ``--allow-edit`` and the bearer token, always.

* Editing is off unless ``wired run --allow-edit``; the page then offers the YAML to copy.
* Every edit carries ``Authorization: Bearer TOKEN``, compared in constant time, on loopback
  too: any process of the box, and any page the operator's browser opens, reaches loopback.
  The token is the one in ``--edit-token-file``; without one, the daemon makes a random one
  at start and prints the page's link with it once (``page_link``, as Jupyter does). The
  link carries it in the fragment (``#token=``), which the browser never sends: the page
  keeps it for the tab (sessionStorage) and takes it out of the address bar.
* On a listener that is not loopback, ``--allow-edit`` needs ``--edit-token-file``: a token
  printed into a service's log is no credential to hand around a plant.
* An edit is a JSON POST (``Content-Type: application/json``) from the daemon's own page:
  the port refuses other sites' pages before any route (``wired.observability.guard``).
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from dataclasses import dataclass
from pathlib import Path


class EditSetupError(Exception):
    """``--allow-edit`` cannot be honoured as given; the message is one line for stderr."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or a name) listens on loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


TOKEN_BYTES = 32
"""Of randomness in a token the daemon makes (``secrets.token_urlsafe``)."""


@dataclass(frozen=True, slots=True)
class EditPolicy:
    """Whether the page may write the spec, and the token every edit must show."""

    allowed: bool = False
    token: str | None = None
    generated: bool = False
    """The daemon made the token at start: ``wired run`` prints the page's link with it."""

    def __post_init__(self) -> None:
        if self.allowed and not self.token:
            raise ValueError("an edit policy that allows edits needs a token")

    @property
    def token_required(self) -> bool:
        """Whether an edit needs a bearer token (whenever edits are allowed)."""
        return self.allowed

    def accepts(self, authorization: str | None) -> bool:
        """Whether an ``Authorization`` header value carries the token."""
        if self.token is None:
            return False
        scheme, _, given = (authorization or "").partition(" ")
        if scheme.lower() != "bearer":
            return False
        return hmac.compare_digest(given.strip().encode(), self.token.encode())

    def describe(self) -> dict[str, object]:
        """What the page needs to know (never the token)."""
        return {"allowed": self.allowed, "tokenRequired": self.token_required}


def edit_policy(*, host: str, allow_edit: bool, token_file: Path | None) -> EditPolicy:
    """The policy of ``wired run``'s options; EditSetupError when they do not fit together."""
    token = None
    if token_file is not None:
        try:
            token = token_file.read_text(encoding="utf-8").strip()
        except OSError as exc:
            raise EditSetupError(
                f"cannot read the edit token {token_file}: {exc.strerror or exc}"
            ) from None
        if len(token) < 16:
            raise EditSetupError(f"the edit token in {token_file} is shorter than 16 characters")
    if not allow_edit or token is not None:
        return EditPolicy(allowed=allow_edit, token=token)
    if not is_loopback(host):
        raise EditSetupError(
            f"--allow-edit on {host}, which is not loopback, needs --edit-token-file"
        )
    return EditPolicy(allowed=True, token=secrets.token_urlsafe(TOKEN_BYTES), generated=True)


def page_link(*, host: str, port: int, policy: EditPolicy) -> str:
    """The page's URL; with the token in its fragment when the daemon made the token."""
    if host in ("", "0.0.0.0", "::"):
        host = "127.0.0.1"  # every address: loopback is one of them
    authority = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    link = f"http://{authority}/"
    return f"{link}#token={policy.token}" if policy.generated else link
