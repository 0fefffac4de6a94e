"""What idle sessions cost the daemon: CPU per second of the session pool, quiet cell.

    PYTHONPATH=. .venv/bin/python bench/idle_sessions.py [--sessions 400] [--seconds 20]

A measurement, not a test. One asyncua server runs in a child process (so that its CPU is
not counted here); this process opens ``--sessions`` sessions to it through the daemon's
``SessionPool`` (each with its subscription to model-change events and its keep-alive),
waits for all, then counts its own CPU time (``time.process_time``, which the other work
of a shared machine does not inflate) over ``--seconds`` of quiet. Two conditions in one
run, alternated twice: asyncua's stale-subscription look at its default 0.5 s, and at the
pool's quarter keep-alive. Printed: CPU % of one core per condition and their ratio.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import subprocess
import sys
import time

from wired.opcua.pool import SessionPool
from wired.opcua.settings import ConnectionSettings

SERVER = """
import asyncio, sys
from wired.actor.bootstrap import new_server, endpoint_url
async def main():
    server = await new_server(name="idle", host="127.0.0.1", port=0)
    await server.start()
    print(endpoint_url(server), flush=True)
    await asyncio.Event().wait()
asyncio.run(main())
"""


async def measure(endpoint: str, sessions: int, seconds: float, interval: float | None) -> float:
    """CPU % of one core of ``sessions`` quiet sessions, asyncua looking for stale
    subscriptions every ``interval`` seconds (None: as the pool sets it)."""
    pool = SessionPool(
        settings=lambda name: ConnectionSettings(),
        timeout=lambda name: 30.0,
        on_change=lambda name: None,
    )
    names = [f"s{i}" for i in range(sessions)]
    pool.set_servers({name: f"{endpoint}/{name}" for name in names})
    try:
        for _ in range(20):
            await pool.connect_all()
            if all(pool.client(name) is not None for name in names):
                break
        for name in names:
            client = pool.client(name)
            if client is not None and interval is not None:
                client._stale_check_interval = interval
        await asyncio.sleep(3.0)  # the connects' own work settles
        before = time.process_time()
        await asyncio.sleep(seconds)
        return 100.0 * (time.process_time() - before) / seconds
    finally:
        await pool.close()


async def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sessions", type=int, default=400)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    server = subprocess.Popen(
        [sys.executable, "-c", SERVER], stdout=subprocess.PIPE, text=True, env=os.environ
    )
    try:
        assert server.stdout is not None
        endpoint = server.stdout.readline().strip()
        results: dict[str, list[float]] = {"0.5 s (asyncua)": [], "keep-alive / 4": []}
        for _ in range(2):
            for label, interval in (("0.5 s (asyncua)", 0.5), ("keep-alive / 4", None)):
                results[label].append(
                    await measure(endpoint, args.sessions, args.seconds, interval)
                )
        load = os.getloadavg()[0]
        print(f"{args.sessions} quiet sessions, {args.seconds:g} s each, load {load:.1f}")
        for label, values in results.items():
            shown = ", ".join(f"{v:.2f}" for v in values)
            print(f"  stale look {label:<16} CPU % of a core: {shown}")
        old, new = (min(v) for v in results.values())
        print(f"  ratio (best of each): {new / old:.2f}")
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    asyncio.run(main())
