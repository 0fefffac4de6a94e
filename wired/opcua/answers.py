"""The Browse and Read answers discovery needs, decoded straight from the bytes.

asyncua decodes every answer into its generic dataclasses: per reference three NodeIds, a
QualifiedName and a LocalizedText, each built through reflection and checked on
construction. That was about half of a scan's CPU, for four fields per reference that
discovery reads. Here the common encodings (numeric and string NodeIds, scalars and
arrays of the built-in types a capability's properties have) are read with ``struct``
from the answer's bytes; anything else (a Guid NodeId, an ExpandedNodeId, a
LocalizedText value, a null string) is handed to asyncua's own decoder for that one
element, so that what comes out is what asyncua would have made of it.
``tests/unit/test_opcua_answers.py`` checks both against asyncua on what asyncua encodes.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from asyncua import ua
from asyncua.common.utils import Buffer
from asyncua.ua.ua_binary import get_string_encoding, nodeid_from_binary, struct_from_binary

from wired.model.scan import Scalar, Value

_INT32 = struct.Struct("<i")
_UINT16 = struct.Struct("<H")
_UINT32 = struct.Struct("<I")
_FOUR_BYTE = struct.Struct("<BH")
_NUMERIC = struct.Struct("<HI")
_BROWSE = ua.ObjectIds.BrowseResponse_Encoding_DefaultBinary
_BROWSE_NEXT = ua.ObjectIds.BrowseNextResponse_Encoding_DefaultBinary
_READ = ua.ObjectIds.ReadResponse_Encoding_DefaultBinary
_GOOD_MASK = 0xC0000000


class Unusual(Exception):
    """An answer this module does not decode itself (asyncua does it instead)."""


@dataclass(slots=True)
class Reference:
    """What discovery reads of one ReferenceDescription."""

    node_id: str
    """The target as recorded: asyncua's ``to_string`` of it."""
    identifier: Any
    namespace: int
    kind: ua.NodeIdType
    server_index: int
    browse_name: str | None
    display_name: str | None
    node_class: int

    def target(self) -> ua.NodeId:
        """The target as a NodeId to send (without an ExpandedNodeId's parts)."""
        return ua.NodeId(self.identifier, self.namespace, self.kind)


@dataclass(slots=True)
class BrowseAnswer:
    """One node's BrowseResult: whether it was Good, where to continue, its references."""

    good: bool
    continuation: bytes | None
    references: list[Reference]


def from_asyncua(result: ua.BrowseResult) -> BrowseAnswer:
    """A BrowseResult as asyncua decoded it, as discovery reads it."""
    references = []
    for reference in result.References or []:
        target = reference.NodeId
        name = reference.BrowseName.Name if reference.BrowseName else None
        shown = reference.DisplayName.Text if reference.DisplayName else None
        references.append(
            Reference(
                node_id=str(target.to_string()),
                identifier=target.Identifier,
                namespace=target.NamespaceIndex,
                kind=target.NodeIdType,
                server_index=int(getattr(target, "ServerIndex", 0) or 0),
                browse_name=name,
                display_name=shown,
                node_class=int(reference.NodeClass),
            )
        )
    good = result.StatusCode is None or result.StatusCode.is_good()
    return BrowseAnswer(good, result.ContinuationPoint or None, references)


def browse_answers(data: Buffer, *, next_: bool = False) -> list[BrowseAnswer]:
    """The results of a BrowseResponse (``next_``: a BrowseNextResponse) as discovery
    reads them; raises asyncua's error when the service failed."""
    raw = bytes(data)
    try:
        return _browse(raw, _BROWSE_NEXT if next_ else _BROWSE)
    except (Unusual, IndexError, struct.error):
        kind = ua.BrowseNextResponse if next_ else ua.BrowseResponse
        response = struct_from_binary(kind, Buffer(raw))
        response.ResponseHeader.ServiceResult.check()
        results = response.Parameters.Results if next_ else response.Results
        return [from_asyncua(result) for result in results]


def read_values(data: Buffer, convert: Callable[[ua.DataValue], Value]) -> list[Value]:
    """The values of a ReadResponse; ``convert``: how discovery reads a DataValue that
    asyncua decoded (what a value this module decodes itself must equal)."""
    raw = bytes(data)
    try:
        pos = _header(raw, _READ)
        count, pos = _int32(raw, pos)
        values = []
        for _ in range(max(count, 0)):
            value, end = _data_value(raw, pos)
            if value is None:  # asyncua decodes this one
                buffer = Buffer(raw, pos)
                value = convert(struct_from_binary(ua.DataValue, buffer))
                end = buffer.cur_pos
            values.append(value)
            pos = end
        return values
    except (Unusual, IndexError, struct.error):
        response = struct_from_binary(ua.ReadResponse, Buffer(raw))
        response.ResponseHeader.ServiceResult.check()
        return [convert(result) for result in response.Results]


# ---------------------------------------------------------------------- the encodings


def _int32(raw: bytes, pos: int) -> tuple[int, int]:
    return _INT32.unpack_from(raw, pos)[0], pos + 4


def _string(raw: bytes, pos: int) -> tuple[str | None, int]:
    length = _INT32.unpack_from(raw, pos)[0]
    pos += 4
    if length < 0:
        return None, pos
    end = pos + length
    if end > len(raw):
        raise Unusual("a string beyond the answer")
    return raw[pos:end].decode(get_string_encoding(), errors="surrogateescape"), end


def _skip_bytes(raw: bytes, pos: int) -> int:
    length = int(_INT32.unpack_from(raw, pos)[0])
    return pos + 4 + max(length, 0)


def _node_id(raw: bytes, pos: int) -> tuple[str, Any, int, ua.NodeIdType, int]:
    """A NodeId of the common encodings: its string, identifier, namespace, type, end."""
    encoding = raw[pos]
    identifier: Any
    if encoding == 0:
        identifier = raw[pos + 1]
        return f"i={identifier}", identifier, 0, ua.NodeIdType.TwoByte, pos + 2
    if encoding == 1:
        namespace, identifier = _FOUR_BYTE.unpack_from(raw, pos + 1)
        kind = ua.NodeIdType.FourByte
        end = pos + 4
        text = f"i={identifier}"
    elif encoding == 2:
        namespace, identifier = _NUMERIC.unpack_from(raw, pos + 1)
        kind = ua.NodeIdType.Numeric
        end = pos + 7
        text = f"i={identifier}"
    elif encoding == 3:
        namespace = _UINT16.unpack_from(raw, pos + 1)[0]
        identifier, end = _string(raw, pos + 3)
        if identifier is None:
            raise Unusual("a null string NodeId")
        kind = ua.NodeIdType.String
        text = f"s={identifier}"
    else:
        raise Unusual(f"NodeId encoding {encoding}")
    return (f"ns={namespace};{text}" if namespace else text), identifier, namespace, kind, end


def _skip_node_id(raw: bytes, pos: int) -> int:
    """The end of any NodeId or ExpandedNodeId."""
    encoding = raw[pos]
    kind = encoding & 0x3F
    pos += 1
    if kind == 0:
        pos += 1
    elif kind == 1:
        pos += 3
    elif kind == 2:
        pos += 6
    elif kind in (3, 5):
        pos = _skip_bytes(raw, pos + 2)
    elif kind == 4:
        pos += 18
    else:
        raise Unusual(f"NodeId encoding {encoding}")
    if encoding & 0x80:
        pos = _skip_bytes(raw, pos)
    if encoding & 0x40:
        pos += 4
    return pos


def _skip_diagnostics(raw: bytes, pos: int) -> int:
    mask = raw[pos]
    pos += 1
    pos += 4 * bin(mask & 0x0F).count("1")  # SymbolicId, NamespaceUri, LocalizedText, Locale
    if mask & 0x10:
        pos = _skip_bytes(raw, pos)
    if mask & 0x20:
        pos += 4
    if mask & 0x40:
        pos = _skip_diagnostics(raw, pos)
    return pos


def _header(raw: bytes, expected: int) -> int:
    """Past the answer's type and ResponseHeader; raises its service result if bad."""
    if raw[0] == 1 and raw[1] == 0:  # the answer's type, a four-byte NodeId
        kind, pos = _UINT16.unpack_from(raw, 2)[0], 4
    elif raw[0] == 2 and _UINT16.unpack_from(raw, 1)[0] == 0:  # or a numeric one
        kind, pos = _UINT32.unpack_from(raw, 3)[0], 7
    else:
        raise Unusual("an answer's type of another encoding")
    if kind != expected:
        raise Unusual("another answer than expected")
    pos += 8 + 4  # Timestamp, RequestHandle
    service = _UINT32.unpack_from(raw, pos)[0]
    if service & _GOOD_MASK:
        ua.StatusCode(service).check()
    pos = _skip_diagnostics(raw, pos + 4)
    count, pos = _int32(raw, pos)  # the string table
    for _ in range(max(count, 0)):
        pos = _skip_bytes(raw, pos)
    pos = _skip_node_id(raw, pos)  # the additional header, an ExtensionObject
    encoding = raw[pos]
    pos += 1
    if encoding & 0x03:
        pos = _skip_bytes(raw, pos)
    return pos


def _browse(raw: bytes, expected: int) -> list[BrowseAnswer]:
    pos = _header(raw, expected)
    count, pos = _int32(raw, pos)
    answers = []
    for _ in range(max(count, 0)):
        status = _UINT32.unpack_from(raw, pos)[0]
        pos += 4
        length, pos = _int32(raw, pos)
        continuation = raw[pos : pos + length] if length > 0 else None
        pos += max(length, 0)
        references: list[Reference] = []
        total, pos = _int32(raw, pos)
        for _ in range(max(total, 0)):
            pos = _skip_node_id(raw, pos) + 1  # ReferenceTypeId, IsForward
            start = pos
            if raw[pos] & 0xC0:  # an ExpandedNodeId's parts: asyncua reads it
                buffer = Buffer(raw, pos)
                target = nodeid_from_binary(buffer)
                pos = buffer.cur_pos
                text, identifier = str(target.to_string()), target.Identifier
                namespace, kind = target.NamespaceIndex, target.NodeIdType
                server = int(getattr(target, "ServerIndex", 0) or 0)
            else:
                try:
                    text, identifier, namespace, kind, pos = _node_id(raw, pos)
                except Unusual:
                    buffer = Buffer(raw, start)
                    target = nodeid_from_binary(buffer)
                    pos = buffer.cur_pos
                    text, identifier = str(target.to_string()), target.Identifier
                    namespace, kind = target.NamespaceIndex, target.NodeIdType
                server = 0
            pos += 2  # the browse name's namespace index
            name, pos = _string(raw, pos)
            mask = raw[pos]
            pos += 1
            if mask & 0x01:
                pos = _skip_bytes(raw, pos)  # the locale
            shown = None
            if mask & 0x02:
                shown, pos = _string(raw, pos)
            node_class = _UINT32.unpack_from(raw, pos)[0]
            pos = _skip_node_id(raw, pos + 4)  # TypeDefinition
            references.append(
                Reference(text, identifier, namespace, kind, server, name, shown, node_class)
            )
        good = not status & _GOOD_MASK
        answers.append(BrowseAnswer(good, continuation, references))
    return answers


_SCALARS: dict[int, struct.Struct] = {
    1: struct.Struct("<?"),
    2: struct.Struct("<b"),
    3: struct.Struct("<B"),
    4: struct.Struct("<h"),
    5: struct.Struct("<H"),
    6: struct.Struct("<i"),
    7: struct.Struct("<I"),
    8: struct.Struct("<q"),
    9: struct.Struct("<Q"),
    10: struct.Struct("<f"),
    11: struct.Struct("<d"),
}
_STRING, _NODE_ID = 12, 17
_NAMES = {int(t.value): t.name for t in ua.VariantType}


def _element(raw: bytes, pos: int, kind: int) -> tuple[Scalar, int]:
    """One value of a Variant, as ``_scalar`` of the browser makes it; Unusual if other."""
    shape = _SCALARS.get(kind)
    if shape is not None:
        return shape.unpack_from(raw, pos)[0], pos + shape.size
    if kind == _STRING:
        text, pos = _string(raw, pos)
        if text is None:
            raise Unusual("a null string")
        return text, pos
    if kind == _NODE_ID:
        if raw[pos] & 0xC0:
            raise Unusual("flags on a NodeId")
        text, _, _, _, pos = _node_id(raw, pos)
        return text, pos
    raise Unusual(f"variant type {kind}")


def _data_value(raw: bytes, pos: int) -> tuple[Value | None, int]:
    """One DataValue as discovery reads it, and its end; None where asyncua must decode."""
    try:
        mask = raw[pos]
        pos += 1
        value: Value | None = None
        if mask & 0x01:
            encoding = raw[pos]
            pos += 1
            kind = encoding & 0x3F
            if encoding & 0x40 or kind not in _NAMES or kind == 0:
                raise Unusual("dimensions, or no value")
            if encoding & 0x80:
                count, pos = _int32(raw, pos)
                if count < 0:
                    raise Unusual("a null array")
                items = []
                for _ in range(count):
                    item, pos = _element(raw, pos, kind)
                    items.append(item)
                value = Value(type=_NAMES[kind], value=tuple(items), array=True)
            else:
                scalar, pos = _element(raw, pos, kind)
                value = Value(type=_NAMES[kind], value=scalar)
        status = 0
        if mask & 0x02:
            status = _UINT32.unpack_from(raw, pos)[0]
            pos += 4
        pos += 8 * bool(mask & 0x04) + 2 * bool(mask & 0x10)
        pos += 8 * bool(mask & 0x08) + 2 * bool(mask & 0x20)
    except (Unusual, IndexError, struct.error):
        return None, pos
    if status & _GOOD_MASK or value is None:
        return None, pos  # rare: asyncua says how it reads
    return value, pos
