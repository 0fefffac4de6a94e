"""A two-server cell (tests/integration/sdk_cell.py) as a process, for a daemon to govern.

    python -m tests.deploy.cell

Prints one JSON line with the servers' endpoints once both listen on 127.0.0.1, then runs
until SIGTERM, SIGINT or the end of its standard input (so it never outlives its test).
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import sys

from tests.integration.sdk_cell import gripper_server, robot_server


async def serve() -> None:
    """Start the gripper and the robot, say where they are, wait to be stopped."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    stdin = sys.stdin.fileno()

    def on_input() -> None:
        if not os.read(stdin, 4096):
            stop.set()

    loop.add_reader(stdin, on_input)
    async with gripper_server() as gripper, robot_server() as robot:
        print(json.dumps({"gripper": gripper.url, "robot": robot.url}), flush=True)
        await stop.wait()
    loop.remove_reader(stdin)


def main() -> None:
    """Run the cell; asyncua's goodbyes to clients that already left are not errors here."""
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    asyncio.run(serve())


if __name__ == "__main__":
    main()
