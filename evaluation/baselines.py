"""Count-based baselines for next-primitive prediction.

Each ranker is fitted on the train sequences and ranks *all* primitives of the domain
for a history (the primitives so far, oldest first), best first, so Top-k is a prefix
of the ranking. Every ranking is total and deterministic: ties are broken by global
frequency (how often a primitive is the next one in train) and then by name, so a
primitive never seen in train still gets a rank, last.

    majority  the most frequent next primitive in train, whatever the history
    bigram    P(u' | u) from the train transitions, add-one smoothed
    trigram   P(u' | u2, u1) where the context (u2, u1) occurs in train, backing off to
              the bigram (and its ties to the unigram) where it does not or ties
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Protocol

__all__ = ["Bigram", "Majority", "Ranker", "Trigram"]


class Ranker(Protocol):
    name: str

    def fit(self, train: Iterable[Sequence[str]]) -> Ranker: ...

    def rank(self, history: Sequence[str]) -> list[str]: ...


class Majority:
    """Ignores the history: ranks by how often each primitive is the next one in train
    (positions t >= 1, i.e. the quantity the evaluation predicts)."""

    name = "majority"

    def __init__(self, primitives: Iterable[str]):
        self.primitives = tuple(primitives)
        self.next_counts: Counter[str] = Counter()

    def fit(self, train: Iterable[Sequence[str]]) -> Majority:
        self.next_counts = Counter(p for seq in train for p in seq[1:])
        unknown = set(self.next_counts) - set(self.primitives)
        if unknown:
            raise ValueError(f"train primitives {sorted(unknown)} are not among the ranked ones")
        self._order = sorted(self.primitives, key=self._global)
        return self

    def _global(self, p: str) -> tuple[int, str]:
        """The tie-break of every ranker: more frequent next primitive first, then by name."""
        return (-self.next_counts[p], p)

    def rank(self, history: Sequence[str]) -> list[str]:
        return list(self._order)


class Bigram(Majority):
    """Markov chain of order 1: P(u' | u) = (n(u, u') + 1) / (n(u) + |U|).

    Add-one smoothing keeps the probabilities defined for unseen pairs; it does not change
    the order within a row, so the ranking is by pair count, ties by global frequency (an
    unseen previous primitive therefore ranks as the majority class does)."""

    name = "bigram"

    def fit(self, train: Iterable[Sequence[str]]) -> Bigram:
        train = [list(s) for s in train]
        super().fit(train)
        self.pairs: Counter[tuple[str, str]] = Counter(p for seq in train for p in itertools.pairwise(seq))
        self._rows: dict[str, list[str]] = {}
        return self

    def probability(self, before: str, after: str) -> float:
        row = sum(self.pairs[(before, p)] for p in self.primitives)
        return (self.pairs[(before, after)] + 1) / (row + len(self.primitives))

    def rank(self, history: Sequence[str]) -> list[str]:
        if not history:
            return super().rank(history)
        u = history[-1]
        if u not in self._rows:  # 16-19 primitives: one sort per previous primitive, cached
            self._rows[u] = sorted(self.primitives, key=lambda p: (-self.probability(u, p), *self._global(p)))
        return list(self._rows[u])


class Trigram(Bigram):
    """Markov chain of order 2 with back-off: rank by n(u2, u1, u'), ties (and unseen
    contexts, where every count is 0) by the bigram, then by global frequency.

    The back-off is lexicographic (a seen context decides outright), which is the cheap,
    parameter-free variant; with 16-19 primitives and ~10^4-10^5 train transitions most
    contexts are seen often, so interpolation weights would change little."""

    name = "trigram"

    def fit(self, train: Iterable[Sequence[str]]) -> Trigram:
        train = [list(s) for s in train]
        super().fit(train)
        self.triples: Counter[tuple[str, str, str]] = Counter(
            (a, b, c) for seq in train for a, b, c in zip(seq, seq[1:], seq[2:]))
        self._contexts: dict[tuple[str, str], list[str]] = {}
        return self

    def rank(self, history: Sequence[str]) -> list[str]:
        if len(history) < 2:
            return super().rank(history)
        ctx = (history[-2], history[-1])
        if ctx not in self._contexts:
            bigram = {p: i for i, p in enumerate(super().rank(history))}
            self._contexts[ctx] = sorted(self.primitives, key=lambda p: (-self.triples[(*ctx, p)], bigram[p]))
        return list(self._contexts[ctx])
