"""Browse and Read answers decoded from their bytes are what asyncua's decoder makes of
the same bytes, for every NodeId encoding, ExpandedNodeId parts, value type and mask."""

from __future__ import annotations

import uuid
from typing import Any

import pytest
from asyncua import ua
from asyncua.common.utils import Buffer
from asyncua.ua.ua_binary import struct_from_binary, struct_to_binary
from hypothesis import given, settings
from hypothesis import strategies as st

from wired.opcua.answers import browse_answers, from_asyncua, read_values
from wired.opcua.browser import value_of

texts = st.text(max_size=12)
names = st.one_of(st.none(), texts)


@st.composite
def node_ids(draw: st.DrawFn, *, expanded: bool = False) -> ua.NodeId:
    """A NodeId of any encoding (an ExpandedNodeId with its parts where ``expanded``)."""
    kind = draw(st.sampled_from(["two", "four", "numeric", "string", "guid", "bytes"]))
    namespace = draw(st.integers(0, 300))
    if kind == "two":
        node: ua.NodeId = ua.TwoByteNodeId(draw(st.integers(0, 255)))
    elif kind == "four":
        node = ua.FourByteNodeId(draw(st.integers(0, 65535)), min(namespace, 255))
    elif kind == "numeric":
        node = ua.NumericNodeId(draw(st.integers(0, 2**32 - 1)), namespace)
    elif kind == "string":
        node = ua.StringNodeId(draw(st.text(min_size=1, max_size=20)), namespace)
    elif kind == "guid":
        node = ua.GuidNodeId(uuid.UUID(int=draw(st.integers(0, 2**128 - 1))), namespace)
    else:
        node = ua.ByteStringNodeId(draw(st.binary(min_size=1, max_size=8)), namespace)
    if expanded and draw(st.booleans()):
        return ua.ExpandedNodeId(
            node.Identifier,
            node.NamespaceIndex,
            node.NodeIdType,
            draw(st.one_of(st.none(), st.text(min_size=1, max_size=10))),
            draw(st.one_of(st.none(), st.integers(1, 5))),
        )
    return node


@st.composite
def references(draw: st.DrawFn) -> ua.ReferenceDescription:
    """A ReferenceDescription with every field drawn."""
    reference = ua.ReferenceDescription()
    reference.ReferenceTypeId = draw(node_ids())
    reference.IsForward = draw(st.booleans())
    reference.NodeId = draw(node_ids(expanded=True))
    reference.BrowseName = ua.QualifiedName(draw(names), draw(st.integers(0, 9)))
    reference.DisplayName = ua.LocalizedText(draw(names), draw(names))
    reference.NodeClass = draw(st.sampled_from(list(ua.NodeClass)))
    reference.TypeDefinition = draw(node_ids(expanded=True))
    return reference


statuses = st.sampled_from([0, 0x002F0000, 0x80340000, 0x80350000, 0x40000000])


@st.composite
def browse_results(draw: st.DrawFn) -> ua.BrowseResult:
    """A BrowseResult: a status, maybe a continuation point, some references."""
    result = ua.BrowseResult()
    result.StatusCode = ua.StatusCode(draw(statuses))
    result.ContinuationPoint = draw(st.one_of(st.none(), st.binary(max_size=6)))
    result.References = draw(st.lists(references(), max_size=5))
    return result


def header(draw: st.DrawFn) -> ua.ResponseHeader:
    """A ResponseHeader with diagnostics and a string table, the service Good."""
    response = ua.ResponseHeader()
    response.StringTable = draw(st.one_of(st.none(), st.lists(texts, max_size=3)))
    diagnostics = ua.DiagnosticInfo()
    if draw(st.booleans()):
        diagnostics.SymbolicId = 3
        diagnostics.AdditionalInfo = "why"
        diagnostics.InnerStatusCode = ua.StatusCode(0)
    response.ServiceDiagnostics = diagnostics
    return response


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_browse_answers_read_as_asyncua_reads_them(data: st.DataObject) -> None:
    """Every field discovery reads of a Browse or BrowseNext answer equals asyncua's."""
    next_ = data.draw(st.booleans())
    results = data.draw(st.lists(browse_results(), max_size=4))
    if next_:
        response: Any = ua.BrowseNextResponse()
        response.Parameters.Results = results
    else:
        response = ua.BrowseResponse()
        response.Results = results
    response.ResponseHeader = header(data.draw)
    raw = struct_to_binary(response)
    decoded = struct_from_binary(type(response), Buffer(raw))
    expected = decoded.Parameters.Results if next_ else decoded.Results
    assert browse_answers(Buffer(raw), next_=next_) == [from_asyncua(r) for r in expected]


scalars: dict[ua.VariantType, st.SearchStrategy[Any]] = {
    ua.VariantType.Boolean: st.booleans(),
    ua.VariantType.SByte: st.integers(-128, 127),
    ua.VariantType.Byte: st.integers(0, 255),
    ua.VariantType.Int16: st.integers(-(2**15), 2**15 - 1),
    ua.VariantType.UInt16: st.integers(0, 2**16 - 1),
    ua.VariantType.Int32: st.integers(-(2**31), 2**31 - 1),
    ua.VariantType.UInt32: st.integers(0, 2**32 - 1),
    ua.VariantType.Int64: st.integers(-(2**63), 2**63 - 1),
    ua.VariantType.UInt64: st.integers(0, 2**64 - 1),
    ua.VariantType.Float: st.floats(width=32, allow_nan=False),
    ua.VariantType.Double: st.floats(allow_nan=False),
    ua.VariantType.String: names,
    ua.VariantType.NodeId: node_ids(),
    ua.VariantType.LocalizedText: st.builds(ua.LocalizedText, names, names),
    ua.VariantType.QualifiedName: st.builds(ua.QualifiedName, texts, st.integers(0, 9)),
    ua.VariantType.ByteString: st.binary(max_size=5),
}


@st.composite
def data_values(draw: st.DrawFn) -> ua.DataValue:
    """A DataValue: no value, a scalar or an array of a drawn type, any status and stamps."""
    value = ua.DataValue()
    shape = draw(st.sampled_from(["none", "null", "scalar", "array"]))
    kind = draw(st.sampled_from(list(scalars)))
    if shape == "null":
        value.Value = ua.Variant(None, ua.VariantType.Null)
    elif shape == "scalar":
        value.Value = ua.Variant(draw(scalars[kind]), kind)
    elif shape == "array":
        items = draw(st.lists(scalars[kind], max_size=4))
        if kind is ua.VariantType.String:
            items = [item or "" for item in items]  # a null string in an array: asyncua's own
        value.Value = ua.Variant(items, kind, is_array=True)
    if draw(st.booleans()):
        value.StatusCode = ua.StatusCode(draw(statuses))
    if draw(st.booleans()):
        value.SourcePicoseconds = draw(st.integers(0, 9))
    if draw(st.booleans()):
        value.ServerPicoseconds = draw(st.integers(0, 9))
    return value


@settings(max_examples=150, deadline=None)
@given(st.lists(data_values(), max_size=6), st.data())
def test_read_values_are_what_asyncua_reads(
    values: list[ua.DataValue], data: st.DataObject
) -> None:
    """Every value of a Read answer, as discovery reads it, equals its reading of asyncua's
    DataValue decoded from the same bytes."""
    response = ua.ReadResponse()
    response.ResponseHeader = header(data.draw)
    response.Results = values
    try:
        raw = struct_to_binary(response)
    except Exception:  # a value asyncua cannot encode is no answer a server sends
        return
    decoded = struct_from_binary(ua.ReadResponse, Buffer(raw))
    ours, theirs = read_values(Buffer(raw), value_of), [value_of(v) for v in decoded.Results]
    assert ours == theirs
    assert repr(ours) == repr(theirs)  # True is no 1, 1.0 no 1


def test_a_failed_service_raises_its_status() -> None:
    """A Browse whose service result is Bad raises it, as asyncua's decoder does."""
    response = ua.BrowseResponse()
    response.ResponseHeader.ServiceResult = ua.StatusCode(ua.StatusCodes.BadTooManyOperations)
    with pytest.raises(ua.UaStatusCodeError):
        browse_answers(Buffer(struct_to_binary(response)))
