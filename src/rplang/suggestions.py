"""Did-you-mean: the closest known name to a misspelt one, at a bounded cost.

:class:`NameIndex` indexes a pool of names once (case-folded, and by
length); a :class:`Suggester` over one or more pools answers each misspelt name exactly as
``difflib.get_close_matches(name, pool, n=1, cutoff=0.7)`` would, comparing
it only with the names whose length can reach the cutoff. A :class:`Budget`
shared by one check bounds the comparisons of all its suggestions together:
a file of thousands of undefined names (4,000 lines of ``v{i} = w{i};``
once took 24 s) gets suggestions for its first mistakes and plain messages
for the rest, never a search over every name for every name.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable

#: How close a name must be to be suggested (difflib's ratio).
CUTOFF = 0.7
#: Name comparisons one check may spend on suggestions (about 0.1 s); one typo in a
#: 1,000-line program costs a few hundred.
MAX_COMPARISONS = 50_000


class Budget:
    """Comparisons left for the suggestions of one check."""

    def __init__(self, limit: int = MAX_COMPARISONS) -> None:
        self.left = limit

    def take(self, count: int) -> bool:
        """Spend ``count`` comparisons if that many are left; say whether they were."""
        if count > self.left:
            return False
        self.left -= count
        return True


class NameIndex:
    """A pool of names indexed once: case-folded, and by length."""

    def __init__(self, candidates: Iterable[str]) -> None:
        pool = list(dict.fromkeys(candidates))
        self.folded = {c.lower(): c for c in pool}
        self.by_length: dict[int, list[str]] = defaultdict(list)
        for name in pool:
            self.by_length[len(name)].append(name)

    def lengths(self, n: int) -> list[int]:
        """The name lengths whose best possible ratio with a name of length ``n``, 2·min/sum, reaches the cutoff."""
        return [length for length in self.by_length if 2.0 * min(n, length) / ((n + length) or 1) >= CUTOFF]


class Suggester:
    """Suggests the closest name of some pools (a scope's locals, then the globals) to a misspelt one.

    The pools are searched as one list of their names in order, as
    ``get_close_matches`` would search it; each is indexed once and may be
    shared by many suggesters.
    """

    def __init__(self, *pools: NameIndex | Iterable[str], budget: Budget | None = None) -> None:
        self.pools = [p if isinstance(p, NameIndex) else NameIndex(p) for p in pools]
        self.budget = budget if budget is not None else Budget()
        self.memo: dict[str, str] = {}

    def __call__(self, name: str) -> str:
        """`` (did you mean 'x'?)`` for the closest candidate, or ``""``."""
        if name not in self.memo:
            self.memo[name] = self._suggest(name)
        return self.memo[name]

    def _suggest(self, name: str) -> str:
        return did_you_mean(self.closest(name))

    def closest(self, name: str) -> str | None:
        """The candidate a suggestion for ``name`` names, or ``None``."""
        folded = name.lower()
        same = next((p.folded[folded] for p in reversed(self.pools) if folded in p.folded), None)
        if same is not None and same != name:
            return same
        buckets = [pool.by_length[length] for pool in self.pools for length in pool.lengths(len(name))]
        size = sum(len(bucket) for bucket in buckets)  # counted before any comparison, so the budget holds
        if not size or not self.budget.take(size):
            return None
        from difflib import SequenceMatcher  # only for a misspelt name: not on a correct program's path

        matcher = SequenceMatcher()
        matcher.set_seq2(name)
        best: tuple[float, str] | None = None
        for candidate in (c for bucket in buckets for c in bucket):
            matcher.set_seq1(candidate)
            if matcher.quick_ratio() >= CUTOFF and (score := matcher.ratio()) >= CUTOFF:
                best = max(best, (score, candidate)) if best is not None else (score, candidate)
        return best[1] if best is not None else None


def did_you_mean(best: str | None) -> str:
    """`` (did you mean 'x'?)`` for ``best``, or ``""`` for ``None``: the words of every suggestion."""
    return f" (did you mean '{best}'?)" if best is not None else ""


def suggest(name: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``candidates`` to ``name``, or ``""``."""
    return Suggester(candidates)(name)
