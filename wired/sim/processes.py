"""Child processes of the narrated runs (demo, scenarios): a free port, a stop that asks first.

``wired demo`` and ``wired sim scenario`` start ``wired run`` as a process on a port of
their choosing and stop it at the end; both use these, defined once.
"""

from __future__ import annotations

import asyncio
import signal
import socket

STOP_GRACE = 15.0
"""Seconds a process has to finish after SIGTERM before it is killed."""


async def stop_process(process: asyncio.subprocess.Process, *, grace: float = STOP_GRACE) -> None:
    """SIGTERM (a graceful stop), then SIGKILL if it has not exited within ``grace`` seconds."""
    if process.returncode is None:
        process.send_signal(signal.SIGTERM)
        try:
            await asyncio.wait_for(process.wait(), timeout=grace)
        except TimeoutError:
            process.kill()
            await process.wait()


def free_port(preferred: int = 0) -> int:
    """``preferred`` when nothing listens there on loopback, else a free port the OS picks."""
    for wanted in (preferred, 0):
        with socket.socket() as probe:
            try:
                probe.bind(("127.0.0.1", wanted))
            except OSError:
                continue
            return int(probe.getsockname()[1])
    raise OSError("no free loopback port")
