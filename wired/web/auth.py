"""Who may edit the spec from the page: ``--allow-edit``, loopback, and the bearer token.

* Editing is off unless ``wired run --allow-edit``; the page then offers the YAML to copy.
* On a listener that is not loopback, ``--allow-edit`` needs ``--edit-token-file``: the
  daemon refuses to start without it, since anyone on the plant network could rewire the
  cell otherwise. With a token file, every edit must carry ``Authorization: Bearer TOKEN``
  (on loopback too), compared in constant time.
* An edit is a JSON POST (``Content-Type: application/json``) and, when the browser sends
  an ``Origin``, from the daemon's own origin: a page of another site cannot make an
  operator's browser post a form to the daemon (a JSON content type needs a CORS preflight,
  which the daemon never grants).
"""

from __future__ import annotations

import hmac
import ipaddress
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


@dataclass(frozen=True, slots=True)
class EditPolicy:
    """Whether the page may write the spec, and the token it must show."""

    allowed: bool = False
    token: str | None = None

    @property
    def token_required(self) -> bool:
        """Whether an edit needs a bearer token."""
        return self.token is not None

    def accepts(self, authorization: str | None) -> bool:
        """Whether an ``Authorization`` header value passes (always, when no token is set)."""
        if self.token is None:
            return True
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
    if allow_edit and token is None and not is_loopback(host):
        raise EditSetupError(
            f"--allow-edit on {host}, which is not loopback, needs --edit-token-file"
        )
    return EditPolicy(allowed=allow_edit, token=token)
