"""Fast server start: the address-space cache is built once, shared, and used."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

from asyncua import Client

from wired.actor import endpoint_url, new_server, stop_server
from wired.actor.bootstrap import CACHE_BASENAME, ensure_address_space_cache


async def test_cache_is_built_once_and_reused(tmp_path: Path) -> None:
    """The first call builds the cache and its marker; a second call leaves it untouched."""
    shelf = await ensure_address_space_cache(tmp_path)
    assert shelf == tmp_path / CACHE_BASENAME
    assert shelf.is_file()
    files = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    assert any(name.endswith(".dat") for name in files)
    await ensure_address_space_cache(tmp_path)
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == files
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".build")]


async def test_server_from_cache_serves_the_standard_address_space(tmp_path: Path) -> None:
    """A server started from the cache answers browses of the standard nodes."""
    server = await new_server(name="cached", cache_dir=tmp_path)
    await server.start()
    try:
        async with Client(endpoint_url(server)) as client:
            names = {
                (await n.read_browse_name()).Name for n in await client.nodes.root.get_children()
            }
            assert {"Objects", "Types", "Views"} <= names
            assert (await client.nodes.server_state.read_value()) == 0  # Running
    finally:
        await stop_server(server)


BUILDER = (
    "import asyncio, sys; from pathlib import Path;"
    "from wired.actor.bootstrap import ensure_address_space_cache as e;"
    "asyncio.run(e(Path(sys.argv[1])))"
)


async def test_concurrent_builders_produce_one_valid_cache(tmp_path: Path) -> None:
    """Three processes racing to build the cache leave one complete cache behind."""
    procs = [subprocess.Popen([sys.executable, "-c", BUILDER, str(tmp_path)]) for _ in range(3)]
    codes = await asyncio.gather(*(asyncio.to_thread(p.wait, 120) for p in procs))
    assert codes == [0, 0, 0]
    server = await new_server(name="after-race", cache_dir=tmp_path)
    await server.start()
    try:
        async with Client(endpoint_url(server)) as client:
            assert (await client.nodes.objects.read_browse_name()).Name == "Objects"
    finally:
        await stop_server(server)


async def test_many_concurrent_new_servers_do_not_deadlock(tmp_path: Path) -> None:
    """More concurrent new_server calls than worker threads all finish (the cache lock polls)."""
    servers = await asyncio.wait_for(
        asyncio.gather(*(new_server(name=f"s{i}", cache_dir=tmp_path) for i in range(10))),
        timeout=60,
    )
    assert len(servers) == 10
