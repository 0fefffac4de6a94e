"""Error mapping: what went wrong with a server, in words for the finding, and whether to retry.

asyncua raises timeouts, socket errors, status-code errors and its own protocol errors;
discovery turns each into one short sentence for a ``server_unreachable`` finding. The
daemon's retry policy uses ``is_temporary``: a refused connection may heal, a rejected
user or security policy will not until someone changes the settings.
"""

from __future__ import annotations

from asyncua import ua

from wired.opcua.settings import SettingsError

_PERMANENT = frozenset(
    {
        "BadUserAccessDenied",
        "BadIdentityTokenInvalid",
        "BadIdentityTokenRejected",
        "BadSecurityPolicyRejected",
        "BadCertificateInvalid",
        "BadCertificateUntrusted",
        "BadSecurityModeRejected",
    }
)


def status_name(exc: ua.UaStatusCodeError) -> str:
    """The status code's name (``BadTimeout``), or its number when asyncua does not know it."""
    try:
        return str(ua.StatusCode(exc.code).name)
    except Exception:  # an unknown code from a strange server
        return f"0x{exc.code:08X}"


def describe(exc: BaseException, *, timeout: float | None = None) -> str:
    """One sentence saying why a server could not be read, without any secret."""
    if isinstance(exc, TimeoutError):
        return f"no answer within {timeout:g} s" if timeout else "no answer in time"
    if isinstance(exc, SettingsError):
        return f"connection settings: {exc}"
    if isinstance(exc, ConnectionRefusedError):
        return "connection refused (no server listening there)"
    if isinstance(exc, ua.UaStatusCodeError):
        name = status_name(exc)
        if name in _PERMANENT:
            return f"the server refused our security or user ({name})"
        return f"the server answered {name}"
    if isinstance(exc, OSError):
        return f"network error: {exc.strerror or exc}"
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def is_temporary(exc: BaseException) -> bool:
    """Whether trying again later may succeed without anyone changing anything."""
    if isinstance(exc, SettingsError):
        return False
    if isinstance(exc, ua.UaStatusCodeError):
        return status_name(exc) not in _PERMANENT
    return isinstance(exc, TimeoutError | OSError | ConnectionError)
