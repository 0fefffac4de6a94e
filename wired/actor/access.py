"""Who may rewire an actor: users, their roles, and the rule that guards the wiring methods.

When a server authenticates users, SetWiring, ClearWiring and SET_WIRING may be called
only by users holding the wiring role (``contract.WIRING_ROLE``, OPC UA FX's
ConnectionAdmin); everyone else gets BadUserAccessDenied. The rule is an asyncua
permission ruleset, so the refusal happens before the method runs. Passwords are kept as
scrypt hashes, never in clear.

Without user authentication (asyncua's default user manager) this module is not used and
anyone who can reach the server can rewire it. The docs say so.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from asyncua import Server, ua
from asyncua.common.utils import Buffer
from asyncua.crypto.permission_rules import SimpleRoleRuleset, User, UserRole
from asyncua.ua.ua_binary import struct_from_binary

from wired.contract import WIRING_ROLE

_CALL_REQUEST = ua.NodeId(ua.ObjectIds.CallRequest_Encoding_DefaultBinary)
_SCRYPT = {"n": 2**14, "r": 8, "p": 1}


def hash_password(password: str, *, salt: bytes | None = None) -> str:
    """A storable scrypt hash of ``password`` (``scrypt$<salt hex>$<hash hex>``)."""
    salt = salt or secrets.token_bytes(16)
    digest = hashlib.scrypt(password.encode("utf-8"), salt=salt, **_SCRYPT)
    return f"scrypt${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    """Whether ``password`` matches a hash made by ``hash_password`` (constant time)."""
    try:
        scheme, salt_hex, digest_hex = stored.split("$")
        salt, expected = bytes.fromhex(salt_hex), bytes.fromhex(digest_hex)
    except ValueError:
        return False
    if scheme != "scrypt":
        return False
    actual = hashlib.scrypt(password.encode("utf-8"), salt=salt, **_SCRYPT)
    return hmac.compare_digest(actual, expected)


@dataclass(frozen=True, slots=True)
class Account:
    """One user of an actor server: a password hash and the roles held."""

    name: str
    password_hash: str
    roles: frozenset[str] = frozenset()


class UserDirectory:
    """An asyncua user manager over a fixed set of accounts, optionally admitting anonymous.

    Authenticated users get asyncua's ``User`` role (read, write, browse, call); the wiring
    role is looked up by name in ``WiringAccessRule``. Anonymous clients, when admitted,
    may read and browse but never rewire.
    """

    def __init__(self, accounts: Iterable[Account], *, allow_anonymous: bool = True) -> None:
        self.accounts: Mapping[str, Account] = {account.name: account for account in accounts}
        self.allow_anonymous = allow_anonymous

    def get_user(
        self,
        iserver: Any,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> User | None:
        """asyncua's hook: the User for these credentials, or None to refuse the session."""
        if username is None:
            return User(role=UserRole.User, name=None) if self.allow_anonymous else None
        account = self.accounts.get(username)
        if (
            account is None
            or password is None
            or not verify_password(password, account.password_hash)
        ):
            return None
        return User(role=UserRole.User, name=username)

    def may_rewire(self, user: User | None) -> bool:
        """Whether ``user`` holds the wiring role."""
        if user is None or user.name is None:
            return False
        account = self.accounts.get(user.name)
        return account is not None and WIRING_ROLE in account.roles


class WiringAccessRule(SimpleRoleRuleset):  # type: ignore[misc]  # asyncua is untyped
    """asyncua's default role rules, plus: wiring methods only for the wiring role."""

    def __init__(self, directory: UserDirectory) -> None:
        super().__init__()
        self.directory = directory
        self.wiring_methods: set[ua.NodeId] = set()

    def guard(self, method_ids: Iterable[ua.NodeId]) -> None:
        """Put these methods behind the wiring role."""
        self.wiring_methods.update(method_ids)

    def check_validity(self, user: User, action_type_id: ua.NodeId, body: Any) -> bool:
        """asyncua's hook: False refuses the whole request with BadUserAccessDenied."""
        if not super().check_validity(user, action_type_id, body):
            return False
        if action_type_id != _CALL_REQUEST or not self.wiring_methods:
            return True
        if self.directory.may_rewire(user):
            return True
        return not self._calls_wiring_method(body)

    def _calls_wiring_method(self, body: Any) -> bool:
        # Parse a copy: asyncua parses the same buffer again to run the request.
        try:
            request = struct_from_binary(ua.CallParameters, _copy(body))
        except Exception:  # unparseable: let asyncua's own parser answer it
            return False
        return any(item.MethodId in self.wiring_methods for item in request.MethodsToCall or [])


def require_users(server: Server, users: UserDirectory) -> WiringAccessRule:
    """Make ``server`` (not yet started) authenticate ``users`` and guard the wiring methods.

    Returns the rule; the host guards each Wiring method with it as the method is added.
    """
    rule = WiringAccessRule(users)
    server.iserver.set_user_manager(users)
    tokens = [ua.UserNameIdentityToken]
    if users.allow_anonymous:
        tokens.append(ua.AnonymousIdentityToken)
    server.set_identity_tokens(tokens)
    # asyncua binds the ruleset into each endpoint's policy when the server starts, and
    # takes it only with the list of security policies. asyncua 2.1 has no public getter
    # of that list and no setter of the ruleset alone, and a vendor's own server may have
    # set any list; so this is the one place the SDK reads asyncua's private
    # ``_security_policy``, to hand the list back unchanged.
    server.set_security_policy(server._security_policy, permission_ruleset=rule)
    return rule


def _copy(body: Any) -> Buffer:
    return body.copy() if isinstance(body, Buffer) else Buffer(bytes(body))
