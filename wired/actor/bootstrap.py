"""Start and stop asyncua servers quickly: the address-space cache, port 0, a prompt stop.

asyncua fills the standard address space of every new server in about a second. Its
``Server.init(shelf_file=...)`` can load it lazily from a shelve cache instead (tens of
milliseconds), but asyncua 2.1 only uses the cache when a file with the exact given name
(or with ``.db``) exists, and on a Python whose shelve falls back to ``dbm.dumb`` the cache
is written as ``NAME.dat``/``NAME.dir``: the cache would be rebuilt on every start. We
build it once, atomically, then leave an empty marker file under the exact name.

Stopping a server waits up to a second for its clock task to wake; we cancel that task.

``new_server(certificate=, private_key=, trust=)`` returns a secured server: see
``wired.actor.security``.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

from asyncua import Server, ua

CACHE_BASENAME = "asyncua-address-space"


def default_cache_dir() -> Path:
    """Where the address-space cache lives unless the caller says otherwise."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "wired"


async def ensure_address_space_cache(cache_dir: Path) -> Path:
    """Build the standard address-space cache in ``cache_dir`` once; return its shelf path.

    Safe when several processes race: one builds under an exclusive lock in a temporary
    folder and moves the files into place before the marker appears; the others wait for
    the lock and find the marker. A cache in use is never replaced (dbm.dumb reopens its
    data file on every read).
    """
    shelf = cache_dir / CACHE_BASENAME
    if shelf.is_file():
        return shelf
    # Poll a non-blocking lock rather than block a worker thread on it: asyncua itself
    # needs worker threads to build the cache, and with every worker blocked on the lock
    # concurrent callers would deadlock the holder.
    lock = await _lock_exclusive(cache_dir)
    try:
        if shelf.is_file():
            return shelf
        workdir = Path(await asyncio.to_thread(tempfile.mkdtemp, ".build", "", cache_dir))
        try:
            scratch = Server()
            # A missing file makes asyncua fill the address space and write the shelf.
            await scratch.init(shelf_file=workdir / CACHE_BASENAME)
            await asyncio.to_thread(_install, workdir, cache_dir, shelf)
        finally:
            await asyncio.to_thread(shutil.rmtree, workdir, True)
    finally:
        os.close(lock)
    return shelf


def _install(workdir: Path, cache_dir: Path, shelf: Path) -> None:
    """Move the built cache files into place, then create the marker."""
    for built in workdir.iterdir():
        os.replace(built, cache_dir / built.name)
    shelf.touch()


async def _lock_exclusive(cache_dir: Path) -> int:
    """Hold an exclusive flock on the cache's lock file; closing the descriptor releases it."""
    cache_dir.mkdir(parents=True, exist_ok=True)  # noqa: ASYNC240
    fd = os.open(cache_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            await asyncio.sleep(0.02)


async def new_server(
    *,
    name: str,
    host: str = "127.0.0.1",
    port: int = 0,
    cache_dir: Path | None = None,
    security: Sequence[ua.SecurityPolicyType] | None = None,
    certificate: Path | None = None,
    private_key: Path | None = None,
    trust: Sequence[Path] = (),
) -> Server:
    """An initialised (not yet started) asyncua server on ``host:port`` using the cache.

    Without ``certificate`` the server is unsecured (``security`` defaults to NoSecurity,
    said explicitly rather than asyncua's default list of policies that cannot work
    without a certificate). With ``certificate``, ``private_key`` and ``trust`` (folders of
    trusted CA or client certificates) it is secured as ``secure_server`` says.
    """
    shelf = await ensure_address_space_cache(cache_dir or default_cache_dir())
    server = Server()
    await server.init(shelf_file=shelf)
    server.set_server_name(name)
    server.set_endpoint(f"opc.tcp://{host}:{port}/")
    # Who the machine is (a daemon may pin it, ``servers.NAME.applicationUri``): the same
    # URI its certificate names when it is secured (``wired.actor.pki.application_uri``).
    await server.set_application_uri(f"urn:wired:{name}")
    # Anonymous only until the vendor enables users (ActorHost.attach(users=...) does).
    server.set_identity_tokens([ua.AnonymousIdentityToken])
    if certificate is None and private_key is None:
        server.set_security_policy(list(security or (ua.SecurityPolicyType.NoSecurity,)))
        return server
    if certificate is None or private_key is None:
        raise ValueError("a secured server needs both a certificate and a private key")
    from wired.actor.security import SECURE_POLICIES, secure_server

    await secure_server(
        server,
        certificate=certificate,
        private_key=private_key,
        trust=trust,
        policies=security or SECURE_POLICIES,
    )
    return server


def bound_port(server: Server) -> int:
    """The TCP port a started server listens on (the real one when it was asked for 0)."""
    listener = server.bserver._server  # asyncua keeps the asyncio.Server there
    if listener is None or not listener.sockets:
        raise RuntimeError("server is not listening")
    return int(listener.sockets[0].getsockname()[1])


def endpoint_url(server: Server, host: str = "127.0.0.1") -> str:
    """The opc.tcp URL clients use to reach a started server."""
    return f"opc.tcp://{host}:{bound_port(server)}"


async def stop_server(server: Server) -> None:
    """Stop a server at once instead of waiting for its clock task to wake up."""
    internal = server.iserver
    clock = internal.time_task
    internal.time_task = None
    if clock is not None:
        clock.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await clock
    await server.stop()
