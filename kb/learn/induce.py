"""Inducing the primitives' definitions from their examples: binding, conditions, weights, threshold.

The method (a discriminative linear model; README, "Learning the library"):

* **binding**: the primitive's arity is that of its labels' arguments (the most common); slot 1 is
  the manipulator, every other slot the most specific kind all its examples' objects share by
  category (support; for the third slot recipient, for the second of three tool), else ``target``
  where none of them is a surface, else ``patient`` (kb/rules/roles.lp). As in the hand-written
  library, only the third argument is a recipient and only a middle one a tool: a cup that is
  approached is a target, whatever its category could receive. A widened primitive's third slot
  (its labels name two arguments; kb/learn/library.py, ``context``) is of kind ``context``: bound to
  the chain's context alone (kb/learn/examples.py ``context_of``), as the rules bind it.
* **instances**: at every labelled event, every binding of every learned primitive whose objects
  fit its slots; the labelled one (the label's primitive with its own arguments) is the answer.
* **conditions and weights**: every candidate (phase, type, pair of slots, value) is a feature
  (the confidence with which it held); the weights of all primitives are fitted jointly, as the
  multinomial logistic regression over each event's instances and idle (kb/learn/model.py, L1:
  a condition that tells a primitive from none of its confusers weighs 0 and is dropped; one that
  argues against it weighs less than 0). Each event weighs (events with its label)^-BALANCE in the
  loss (class balance: a rare primitive is not outweighed by approach and retreat). Weights are
  written in permille.
* **the expert prior** (``expert_prior``, off where kb.learn.model.PRIOR is 0): the weights start
  from the hand-written definition read as a linear score (a condition 1 / (2 |Pre|) or 1 / (2 |Post|)
  times PRIOR_SCALE, as sigma shares it out) and are pulled back toward it, so that where
  the demonstrations are silent (a relation they never show, a scene unlike theirs) the expert's
  conditions still decide, and where they speak they move the weights.
* **threshold**: the model's bias theta, fitted with it against the events labelled idle and at
  least THETA_MIN (an instance with nothing in its favour is not feasible: idle means nothing
  fits); threshold(P, T) with T = 500 theta, as decide.lp compares 2T with the weighted sum.
* **psi**: transitions between consecutive runs of labels, add-one smoothed over the domain's
  primitives (and from ``idle``: how chains begin), written as log-probabilities: a learned
  primitive's scores are log-odds, and a probability in permille beside them would not count.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from kb.knowledge import Library
from kb.learn import model as recognition
from kb.learn.examples import AFFORD, PHASES, Condition, Examples
from kb.learn.model import Prior, fit, instances
from kb.vocabulary import IDLE, value_from_asp

THIN = 5             # fewer examples than this (or all from one chain): the report says the data is thin
#: an affordance condition's weight is at most 0 (README, "Learning the library": measured both ways)
AFFORD_AGAINST_ONLY = True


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
    scores: tuple[float, ...]                                   # the model's score of each example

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
        if "manipulator" in own or (kind in ("support", "context") and "support" not in own) \
                or (kind == "recipient" and c not in receiving) or (kind == "tool" and "tool" not in own) \
                or (kind == "target" and "support" in own):
            return False
    return True


def bindable(examples: dict[int, Examples], primitives: list[str], arities: dict[str, int],
             roles: dict[str, frozenset[str]], receiving: frozenset[str], widened: frozenset[str] = frozenset()
             ) -> tuple[dict[str, tuple[str, ...]], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per primitive its slot kinds, which example rows' objects fit them, and its own examples
    (a primitive of ``widened``: its last slot the context, module doc)."""
    kinds, fitting, own = {}, {}, {}
    for p in primitives:
        ex = examples[arities[p]]
        own[p] = ex.positive & (ex.label == p)
        kinds[p] = slot_kinds([ex.categories[n] for n in np.flatnonzero(own[p])], ex.arity, roles, receiving)
        fitting[p] = np.array([fits(c, kinds[p], roles, receiving) for c in ex.categories], bool)
        if p in widened:
            kinds[p] = (*kinds[p][:-1], "context")
            fitting[p] &= ex.in_context
        fitting[p] |= own[p]
    return kinds, fitting, own


def expert_prior(library: Library, primitives: list[str], examples: dict[int, Examples],
                 arities: dict[str, int], strength: float, scale: float | None = None) -> Prior:
    """The hand-written definitions of ``primitives`` as the model's prior (module doc): sigma's
    mean over Pre and Post made a sum of weights, times ``scale`` (None: kb.learn.model.PRIOR_SCALE);
    a primitive the library does not define has weights 0."""
    scale = recognition.PRIOR_SCALE if scale is None else scale
    weights = []
    for p in primitives:
        index = {c: n for n, c in enumerate(examples[arities[p]].conditions)}
        w = np.zeros(len(index))
        for phase, written in (("pre", library.pre.get(p, ())), ("post", library.post.get(p, ()))):
            for ty, i, j, value in written:
                w[index[(phase, ty, i, j, value_from_asp(value, ty))]] += scale / (2 * len(written))
        weights.append(w)
    return Prior(tuple(weights), strength)


def induce_all(examples: dict[int, Examples], primitives: list[str], arities: dict[str, int],
               roles: dict[str, frozenset[str]], receiving: frozenset[str], l1: float | None = None,
               theta_min: float | None = None, balance: float | None = None,
               widened: frozenset[str] = frozenset(), written: Library | None = None,
               prior: float | None = None) -> list[Learned]:
    """The definitions of ``primitives`` (each with examples), fitted jointly (module doc); ``l1``,
    ``theta_min``, ``balance``: the model's L1, bias floor and class balance (None: kb.learn.model.L1,
    THETA_MIN, BALANCE); ``widened``: the primitives with a context slot; ``written``: the hand-written
    library, the expert prior of strength ``prior`` (None: kb.learn.model.PRIOR; 0 or no library: none)."""
    kinds, fitting, own = bindable(examples, primitives, arities, roles, receiving, widened)
    features = {a: ex.features for a, ex in examples.items()}
    inst = instances(examples, primitives, arities, fitting)
    strength = recognition.PRIOR if prior is None else prior
    centre = expert_prior(written, primitives, examples, arities, strength) if written and strength > 0 else None
    # an affordance only argues against a primitive (an instance is made feasible by what happened,
    # never by what its objects afford alone: idle still means that nothing fits)
    against_only = {a: np.array([c[0] == AFFORD and AFFORD_AGAINST_ONLY for c in ex.conditions], bool)
                    for a, ex in examples.items()}
    model = fit(inst, features, l1, theta_min=theta_min,
                balance=recognition.BALANCE if balance is None else balance, prior=centre, nonpositive=against_only)
    out = []
    for n, p in enumerate(primitives):
        ex = examples[arities[p]]
        pos, neg = ex.features[own[p]], ex.features[fitting[p] & ~own[p]]
        f_pos = pos.mean(0) if len(pos) else np.zeros(len(ex.conditions))
        f_neg = neg.mean(0) if len(neg) else np.zeros(len(ex.conditions))
        w = np.round(1000 * model.weights[n]).astype(int)
        plain = np.array([c[0] in PHASES for c in ex.conditions])
        if not (w[plain] > 0).any():  # the rules bind a primitive through a pre- or post-condition in its favour
            w[int(np.argmax(np.where(plain, f_pos - f_neg, -np.inf)))] = 1
        chosen = np.flatnonzero(w)
        scores = pos @ (w / 1000) - model.theta[n] if len(pos) else np.zeros(0)
        out.append(Learned(p, kinds[p],
                           tuple((ex.conditions[c], int(w[c]), float(f_pos[c]), float(f_neg[c])) for c in chosen),
                           round(500 * model.theta[n]), int(own[p].sum()),
                           len(set(ex.chain[own[p]].tolist())), int((fitting[p] & ~own[p]).sum()),
                           tuple(float(x) for x in scores)))
    return out


def transition_prior(sequences: list[list[str]], primitives: list[str]) -> dict[tuple[str, str], int]:
    """1000 ln psi(P | P0) from the runs of consecutive labels, add-one smoothed; P0 = idle: the first.
    A log-probability, so that `next` (lookahead.lp: the pre-conditions' linear score plus gamma
    times this) is the log-linear model of the label sequences given the state."""
    counts: Counter[tuple[str, str]] = Counter()
    for seq in sequences:
        runs = [p for i, p in enumerate(seq) if i == 0 or seq[i - 1] != p]
        counts.update(zip([IDLE, *runs[:-1]], runs))
    out = {}
    for p0 in [IDLE, *primitives]:
        total = sum(counts[(p0, p)] for p in primitives) + len(primitives)
        for p in primitives:
            out[(p0, p)] = round(1000 * math.log((counts[(p0, p)] + 1) / total))
    return out
