"""Inducing a primitive's definition from its examples: conditions, weights, threshold, binding.

The method (statistical selection with log-odds weights; README, "Learning the library"):

* **binding**: the primitive's arity is that of its labels' arguments (the most common); slot 1 is
  the manipulator, every other slot the most specific kind all its examples' objects share by
  category (support; for the third slot recipient, for the second of three tool), else ``target``
  where none of them is a surface, else ``patient`` (kb/rules/roles.lp). As in the hand-written
  library, only the third argument is a recipient and only a middle one a tool: a cup that is
  approached is a target, whatever its category could receive.
* **examples**: positives are the labelled events with their labels' own arguments; negatives are
  every other (labelled event, binding) whose objects fit those slots: the other primitives'
  events, and this primitive's events bound to other objects.
* **conditions**: for every candidate (phase, type, pair of slots, value), f+ and f- are the mean
  confidence with which it held on the positives and on the negatives, smoothed by half an example
  (Krichevsky-Trofimov), and its weight is the log-odds ln(f+ / f-). A condition is kept where it
  held on at least SUPPORT of the positives (mislabelled events and relations the perception missed
  cannot remove a condition that holds on most of them) and is at least ODDS times as frequent on
  the positives; at most MAX_CONDITIONS per phase, the heaviest first; at least one pre-condition
  (the best by f+ - f-) and, for three slots, conditions on two pairs of them.
* **threshold**: MARGIN times the QUANTILE-th quantile (the example at or below it) of the
  positives' weighted sigma (pre before, post after, their mean): idle still means that nothing
  fits nearly as well as the demonstrations did, and an event a quarter weaker than they were (lower
  confidences) is still recognised; within [MIN_TAU, MAX_TAU].
* **psi**: transitions between consecutive runs of labels, add-one smoothed over the domain's
  primitives (and from ``idle``: how chains begin).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from kb.learn.examples import Condition, Examples
from kb.vocabulary import IDLE

SUPPORT = 0.5        # a condition holds on at least this share of the positives (confidence-weighted)
ODDS = 2.0           # ... and is at least this many times as frequent as on the negatives
MAX_CONDITIONS = 10  # per phase (kb/rules/decide.lp's unit is exact up to 10)
QUANTILE = 0.1
MARGIN = 0.75
MIN_TAU, MAX_TAU = 0.2, 0.9
THIN = 5             # fewer examples than this (or all from one chain): the report says the data is thin


@dataclass(frozen=True)
class Learned:
    """One primitive's induced definition and the statistics behind it."""

    primitive: str
    slots: tuple[str, ...]
    conditions: tuple[tuple[Condition, int, float, float], ...]  # (condition, weight permille, f+, f-)
    threshold: int                                              # permille
    examples: int
    chains: int
    negatives: int
    sigma: tuple[float, ...]                                    # the positives' sigma

    @property
    def thin(self) -> bool:
        return self.examples < THIN or self.chains < 2


def slot_kinds(categories: list[tuple[str, ...]], arity: int, roles: dict[str, frozenset[str]],
               receiving: frozenset[str]) -> tuple[str, ...]:
    """The binding of the module doc from the positives' categories, slot by slot."""
    kinds = ["manipulator"]
    for slot in range(1, arity):
        cats = {c[slot] for c in categories}
        if all("support" in roles.get(c, ()) for c in cats):
            kinds.append("support")
        elif slot == 2 and all(c in receiving for c in cats):
            kinds.append("recipient")
        elif slot == 1 and arity == 3 and all("tool" in roles.get(c, ()) for c in cats):
            kinds.append("tool")
        elif not any("support" in roles.get(c, ()) for c in cats):
            kinds.append("target")
        else:
            kinds.append("patient")
    return tuple(kinds)


def fits(categories: tuple[str, ...], kinds: tuple[str, ...], roles: dict[str, frozenset[str]],
         receiving: frozenset[str]) -> bool:
    """Whether objects of these categories can fill these slots (by category; behaviour is the rules')."""
    for c, kind in zip(categories[1:], kinds[1:]):
        own = roles.get(c, frozenset())
        if "manipulator" in own or (kind == "support" and "support" not in own) \
                or (kind == "recipient" and c not in receiving) or (kind == "tool" and "tool" not in own) \
                or (kind == "target" and "support" in own):
            return False
    return True


def sigma(features: np.ndarray, conditions: list[Condition], weights: np.ndarray) -> np.ndarray:
    """Weighted sigma of every example: (pre + post) / 2, a phase without conditions counting 0."""
    phase = np.array([c[0] == "pre" for c in conditions])
    out = np.zeros(len(features))
    for mask in (phase, ~phase):
        w = weights * mask
        if w.sum() > 0:
            out += features @ w / w.sum()
    return out / 2


def induce(primitive: str, ex: Examples, roles: dict[str, frozenset[str]], receiving: frozenset[str]) -> Learned:
    """The definition of ``primitive`` from the examples of its arity (module doc)."""
    own = ex.positive & (ex.label == primitive)
    kinds = slot_kinds([ex.categories[n] for n in np.flatnonzero(own)], ex.arity, roles, receiving)
    fitting = np.array([fits(c, kinds, roles, receiving) for c in ex.categories], bool)
    negative = fitting & ~own
    pos, neg = ex.features[own], ex.features[negative]
    f_pos = (pos.sum(0) + 0.5) / (len(pos) + 1)
    f_neg = (neg.sum(0) + 0.5) / (len(neg) + 1)
    held = pos.mean(0) if len(pos) else np.zeros(len(ex.conditions))
    odds = np.log(f_pos / f_neg)
    chosen: list[int] = []
    for phase in ("pre", "post"):
        ok = [c for c, cond in enumerate(ex.conditions)
              if cond[0] == phase and held[c] >= SUPPORT and odds[c] >= math.log(ODDS)]
        chosen += sorted(ok, key=lambda c: (-odds[c] * held[c], c))[:MAX_CONDITIONS]
    if not any(ex.conditions[c][0] == "pre" for c in chosen):
        pre = [c for c, cond in enumerate(ex.conditions) if cond[0] == "pre"]
        chosen.append(max(pre, key=lambda c: (held[c] - f_neg[c], -c)))
    if ex.arity == 3:
        pairs = {ex.conditions[c][2:4] for c in chosen}
        if len(pairs) < 2:  # the rules bind three slots through two related pairs (candidates.lp)
            other = [c for c, cond in enumerate(ex.conditions) if cond[2:4] not in pairs and cond[0] == "pre"]
            chosen.append(max(other, key=lambda c: (held[c] - f_neg[c], -c)))
    chosen.sort()
    weights = np.zeros(len(ex.conditions))
    weights[chosen] = np.maximum(odds[chosen], math.log(ODDS) / 2)
    s = sigma(pos, ex.conditions, weights) if len(pos) else np.zeros(0)
    low = float(np.quantile(s, QUANTILE, method="lower")) if len(s) else MAX_TAU
    tau = float(np.clip(MARGIN * low, MIN_TAU, MAX_TAU))
    return Learned(primitive, kinds,
                   tuple((ex.conditions[c], max(1, round(1000 * weights[c])), float(held[c]), float(f_neg[c]))
                         for c in chosen),
                   math.floor(tau * 100) * 10, int(own.sum()), len(set(ex.chain[own].tolist())),
                   int(negative.sum()), tuple(float(x) for x in s))


def transition_prior(sequences: list[list[str]], primitives: list[str]) -> dict[tuple[str, str], int]:
    """psi(P | P0) permille from the runs of consecutive labels, add-one smoothed; P0 = idle: the first."""
    counts: Counter[tuple[str, str]] = Counter()
    for seq in sequences:
        runs = [p for i, p in enumerate(seq) if i == 0 or seq[i - 1] != p]
        counts.update(zip([IDLE, *runs[:-1]], runs))
    out = {}
    for p0 in [IDLE, *primitives]:
        total = sum(counts[(p0, p)] for p in primitives) + len(primitives)
        for p in primitives:
            out[(p0, p)] = round(1000 * (counts[(p0, p)] + 1) / total)
    return out
