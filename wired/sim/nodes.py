"""Small helpers to build a machine's own node set: String NodeIds, variables, methods.

Every node a machine adds gets a String NodeId made of its path (``Plotter/Transport/
Handover/State``) in the machine's namespace, so NodeIds stay the same across restarts and
a wire recorded before a restart still names the right nodes.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
from typing import Any

from asyncua import Node, Server, ua

MethodHandler = Callable[..., Awaitable[Any]]


def nid(ns: int, path: str) -> ua.NodeId:
    """The String NodeId of ``path`` in namespace ``ns``."""
    return ua.NodeId(path, ns)


async def add_object(parent: Node, ns: int, path: str) -> Node:
    """An object whose browse name is the last segment of ``path``."""
    return await parent.add_object(nid(ns, path), ua.QualifiedName(_name(path), ns))


async def add_text(parent: Node, ns: int, path: str, value: str = "") -> Node:
    """A String variable."""
    return await parent.add_variable(
        nid(ns, path), ua.QualifiedName(_name(path), ns), ua.Variant(value, ua.VariantType.String)
    )


async def add_count(parent: Node, ns: int, path: str, value: int = 0) -> Node:
    """A UInt32 counter variable."""
    return await parent.add_variable(
        nid(ns, path), ua.QualifiedName(_name(path), ns), ua.Variant(value, ua.VariantType.UInt32)
    )


async def add_method(
    parent: Node,
    ns: int,
    path: str,
    handler: MethodHandler,
    inputs: Sequence[tuple[str, str]],
    outputs: Sequence[tuple[str, str]],
) -> Node:
    """A method with String arguments, each given as (name, description)."""
    return await parent.add_method(
        nid(ns, path),
        ua.QualifiedName(_name(path), ns),
        handler,
        [_argument(name, text) for name, text in inputs],
        [_argument(name, text) for name, text in outputs],
    )


async def write(server: Server, node: Node | None, value: str | int) -> None:
    """Set a String or UInt32 variable (the value is stored before the call yields)."""
    if node is None:
        return
    kind = ua.VariantType.String if isinstance(value, str) else ua.VariantType.UInt32
    await server.write_attribute_value(node.nodeid, ua.DataValue(ua.Variant(value, kind)))


def strings(args: Sequence[Any], count: int) -> list[str] | None:
    """The method's arguments as strings, or None unless exactly ``count`` Strings came."""
    if len(args) != count:
        return None
    values = []
    for arg in args:
        value = arg.Value if isinstance(arg, ua.Variant) else arg
        if value is None:
            value = ""
        if not isinstance(value, str):
            return None
        values.append(value)
    return values


def _argument(name: str, description: str) -> ua.Argument:
    argument = ua.Argument()
    argument.Name = name
    argument.DataType = ua.NodeId(ua.ObjectIds.String)
    argument.ValueRank = -1
    argument.Description = ua.LocalizedText(description)
    return argument


def _name(path: str) -> str:
    return path.rsplit("/", 1)[-1]
