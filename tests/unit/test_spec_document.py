"""The YAML reader under the spec loader: plain data, and where each value stood."""

from __future__ import annotations

import pytest

from wired.spec.document import parse
from wired.spec.errors import SpecError


def test_positions_of_block_flow_and_sequence_values() -> None:
    """Each key and value is found at its 0-based line and column, in block and flow style."""
    document = parse(b"servers:\n  a: {endpoint: 'x'}\nwires:\n  - b\n", source="s.yaml")
    assert document.data == {"servers": {"a": {"endpoint": "x"}}, "wires": ["b"]}
    assert document.keys[("servers", "a")] == (1, 2)
    assert document.values[("servers", "a", "endpoint")] == (1, 16)
    assert document.values[("wires", 0)] == (3, 4)


def test_merge_keys_give_way_to_the_mappings_own_and_to_earlier_merges() -> None:
    """``<<: [*a, *b]``: the mapping's own keys win, then a's, then b's; merged keys stand
    where the mapping does."""
    text = b"a: &a {p: 1, q: 2}\nb: &b {q: 3, r: 4}\nc:\n  <<: [*a, *b]\n  p: 0\n"
    document = parse(text, source="s.yaml")
    assert document.data["c"] == {"p": 0, "q": 2, "r": 4}
    assert document.values[("c", "p")] == (4, 5)
    assert document.values[("c", "r")] == document.values[("c",)]


def test_a_duplicate_key_is_refused_where_it_is_repeated() -> None:
    """A key given twice in one mapping is an error at its second place."""
    with pytest.raises(SpecError) as caught:
        parse(b"a: 1\nb: 2\na: 3\n", source="s.yaml")
    assert str(caught.value).startswith("s.yaml:3:1:")
    assert 'duplicate key "a"' in str(caught.value)


def test_yaml_12_scalars_and_timestamps_read_as_written() -> None:
    """YAML 1.2: ``NO`` and ``yes`` stay text, 0o17 is octal; a timestamp stays ISO text."""
    document = parse(b"a: NO\nb: yes\nc: 0o17\nd: 2026-12-24T05:00:00Z\n", source="s.yaml")
    assert document.data == {"a": "NO", "b": "yes", "c": 15, "d": "2026-12-24T05:00:00+00:00"}
