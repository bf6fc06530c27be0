"""A set of episode numbers as sorted runs of consecutive numbers: how a checkpoint records
which episodes are in episodes.csv.

A run with B worlds has at most B episodes under way, and every episode before them has been
logged, so the episodes logged are at most B + 1 runs, however many episodes the run has
had: the record's size is bounded by the worlds, not by the run's length. Adding a number
costs a binary search over the runs.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable, Iterator


class Ranges:
    """Disjoint, non-adjacent inclusive runs ``[first, last]``, sorted."""

    def __init__(self, runs: Iterable[tuple[int, int]] = ()):
        self.firsts: list[int] = []
        self.lasts: list[int] = []
        for first, last in runs:
            self.add_run(int(first), int(last))

    def add_run(self, first: int, last: int) -> None:
        """Put ``first..last`` in, merged with the runs it overlaps or touches."""
        if last < first:
            raise ValueError(f"run [{first}, {last}] ends before it starts")
        i = bisect.bisect_left(self.lasts, first - 1)  # the first run ending at first - 1 or on
        j = bisect.bisect_right(self.firsts, last + 1)  # past the last starting by last + 1
        if i < j:
            first, last = min(first, self.firsts[i]), max(last, self.lasts[j - 1])
        self.firsts[i:j], self.lasts[i:j] = [first], [last]

    def add(self, n: int) -> bool:
        """Put ``n`` in; False if it was in already."""
        if n in self:
            return False
        self.add_run(n, n)
        return True

    def __contains__(self, n: int) -> bool:
        i = bisect.bisect_right(self.firsts, n)
        return bool(i) and self.lasts[i - 1] >= n

    def __len__(self) -> int:
        return sum(b - a + 1 for a, b in zip(self.firsts, self.lasts))

    def __iter__(self) -> Iterator[int]:
        for a, b in zip(self.firsts, self.lasts):
            yield from range(a, b + 1)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Ranges) and self.runs() == other.runs()

    def runs(self) -> list[list[int]]:
        """``[[first, last], ...]``: the form a checkpoint's JSON holds."""
        return [[a, b] for a, b in zip(self.firsts, self.lasts)]


__all__ = ["Ranges"]
