"""Disjoint sets (union-find): which items a chain of joins has put together. Pure.

Both groupings of the planner's work use it: the components of a cell (``wired.model.keys``)
and the independent batches of a plan (``wired.model.batches``). Union by size with path
halving: each join and lookup costs next to nothing, whatever the number of items.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from typing import Generic, TypeVar

T = TypeVar("T", bound=Hashable)


class Disjoint(Generic[T]):
    """Items in disjoint sets; ``join`` merges the sets of two items."""

    def __init__(self, items: Iterable[T] = ()) -> None:
        self._parent: dict[T, T] = {}
        self._size: dict[T, int] = {}
        for item in items:
            self.add(item)

    def __contains__(self, item: object) -> bool:
        return item in self._parent

    def add(self, item: T) -> None:
        """``item`` in a set of its own, unless it is in one already."""
        if item not in self._parent:
            self._parent[item] = item
            self._size[item] = 1

    def root(self, item: T) -> T:
        """The item that stands for ``item``'s set (``item`` is added if it is new)."""
        parent = self._parent
        if item not in parent:
            self.add(item)
            return item
        while parent[item] != item:
            parent[item] = parent[parent[item]]
            item = parent[item]
        return item

    def join(self, a: T, b: T) -> T:
        """Merge the sets of ``a`` and ``b``; return the root of the merged set."""
        a, b = self.root(a), self.root(b)
        if a == b:
            return a
        if self._size[a] < self._size[b]:
            a, b = b, a
        self._parent[b] = a
        self._size[a] += self._size[b]
        return a

    def join_all(self, items: Iterable[T]) -> T | None:
        """Merge the sets of all ``items``; return the merged set's root (None: no items)."""
        root: T | None = None
        for item in items:
            root = self.root(item) if root is None else self.join(root, item)
        return root

    def sets(self) -> list[frozenset[T]]:
        """Every set, in the order its first item was added."""
        groups: dict[T, list[T]] = {}
        for item in self._parent:
            groups.setdefault(self.root(item), []).append(item)
        return [frozenset(group) for group in groups.values()]
