"""The library as one multiclass linear model, fitted jointly over all primitives.

At every labelled event the reasoner picks one instance (a primitive and a binding of its slots)
or `idle`: an argmax. The model scores an instance of P with features f (the confidence with
which each candidate condition held, kb/learn/examples.py) as

    s(P, f) = w_P . f - theta_P           (idle scores 0)

and is fitted as a conditional logit over the event's instances and idle (multinomial logistic
regression, L1- and lightly L2-regularised, proximal gradient): a weight is positive where the
relation tells P from the instances it competes with, negative where it argues against P, and 0
(the condition is dropped) where it tells nothing; each event's loss weighs by the rarity of its label
(``event_weights``, class balance). theta_P, the bias, is fitted with it against
the events labelled idle, and kept at or above THETA_MIN so that an instance of which nothing
holds is never feasible: idle still means that nothing fits. kb/rules/decide.lp reproduces the
score exactly in integers: weights permille, threshold(P, T) with 2T = 1000 theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kb.learn.examples import Examples
from kb.vocabulary import IDLE

L1 = 0.001           # per event: the price of a condition (sparsity)
L2 = 0.001
THETA_MIN = 0.5      # an instance with nothing in its favour scores at most -THETA_MIN
STEPS = 1500
RATE = 0.5
#: the recognition model's class balance: an event labelled P weighs (events labelled P)^-BALANCE,
#: normalised to a mean of 1, so that a rare primitive's few examples (lift, place, insert, close) are
#: not outweighed by approach and retreat (0: every event alike). Chosen by leave-one-seed-out on the
#: Meta-World train seeds, truth path: 0 / 0.25 / 0.5 / 0.75 / 1: 124 / 125 / 126 / 125 / 123 of 146
#: events, masks 42 / 42 / 42 / 40 / 39 of 62 (README, "Learning the library from demonstrations")
BALANCE = 0.5
#: the expert prior (``Prior``): how strongly the weights are pulled toward the hand-written library's
#: (an L2 penalty on w - w0, per event like the loss; 0: no prior, the weights shrink toward 0), and
#: the hand-written conditions' worth in logits (a written sigma of 1 is PRIOR_SCALE)
PRIOR = 0.0
PRIOR_SCALE = 5.0


@dataclass(frozen=True)
class Instances:
    """Every (event, primitive, binding) the model chooses among, struct of arrays.

    ``features[n]`` are instance n's condition features over its arity's candidate conditions
    (rows of that arity's Examples: ``row[n]``); ``event[n]`` its event (0..E-1), ``primitive[n]``
    the primitive's index, ``gold[n]`` whether it is the event's labelled instance. ``idle[e]``:
    event e is labelled idle (then no instance is gold)."""

    primitives: tuple[str, ...]
    arity: tuple[int, ...]             # per primitive
    primitive: np.ndarray              # (N,) int
    event: np.ndarray                  # (N,) int
    row: np.ndarray                    # (N,) int: the row of the arity's Examples
    gold: np.ndarray                   # (N,) bool
    idle: np.ndarray                   # (E,) bool

    def __post_init__(self) -> None:
        n = len(self.primitive)
        if not (len(self.event) == len(self.row) == len(self.gold) == n):
            raise ValueError("instances' arrays differ in length")
        if n and self.event.max() >= len(self.idle):
            raise ValueError("an instance of an event that is not counted")


@dataclass(frozen=True)
class Model:
    """The fitted model: per primitive its weights w_P and bias theta_P (module doc)."""

    primitives: tuple[str, ...]
    weights: tuple[np.ndarray, ...]    # per primitive, over its arity's candidate conditions
    theta: np.ndarray                  # per primitive


@dataclass(frozen=True)
class Prior:
    """What the weights are pulled toward where the data is silent: per primitive the weights w0 of
    its hand-written definition read as a linear score (kb/learn/induce.py ``expert_prior``), and the
    pull's ``strength`` (L2 on w - w0; the L1 then prices a condition's departure from w0, so a
    hand-written condition is kept unless the data argues against it and a new one is added only
    where the data argues for it). The bias is not pulled: the hand-written tau_feas is what fails
    as confidences fall (README, "Scoring that degrades gracefully"), and where theta lies is what
    the events labelled idle tell."""

    weights: tuple[np.ndarray, ...]    # per primitive, over its arity's candidate conditions
    strength: float

    def __post_init__(self) -> None:
        if self.strength < 0:
            raise ValueError(f"a prior's strength must be at least 0, not {self.strength}")


def _softmax_by_event(scores: np.ndarray, event: np.ndarray, events: int) -> np.ndarray:
    """Per instance its probability under the softmax within its event, idle (score 0) included."""
    top = np.zeros(events)
    np.maximum.at(top, event, scores)
    e = np.exp(scores - top[event])
    total = np.exp(-top)
    np.add.at(total, event, e)
    share: np.ndarray = e / total[event]
    return share


def event_weights(inst: Instances, balance: float) -> np.ndarray:
    """Per event its weight in the loss: (events with the same label)^-balance, mean 1 over the counted events."""
    label = np.full(len(inst.idle), -1)
    label[inst.event[inst.gold]] = inst.primitive[inst.gold]
    counted = inst.idle | (label >= 0)
    label[inst.idle] = len(inst.primitives)  # idle is a class of its own
    weight = np.zeros(len(inst.idle))
    classes, counts = np.unique(label[counted], return_counts=True)
    weight[counted] = (counts[np.searchsorted(classes, label[counted])] ** -balance).astype(float)
    if counted.any():
        weight[counted] /= weight[counted].mean()
    return weight


def fit(inst: Instances, features: dict[int, np.ndarray], l1: float | None = None, steps: int = STEPS,
        theta_min: float | None = None, balance: float = 0.0, prior: Prior | None = None,
        nonpositive: dict[int, np.ndarray] | None = None) -> Model:
    """The L1-regularised conditional logit of the module doc, by proximal gradient descent with
    momentum (FISTA) on the mean log-loss over the events (each weighed by ``event_weights``); ``l1``,
    ``theta_min``: None for L1, THETA_MIN; ``balance``: event_weights' exponent (the recognition model's
    is BALANCE, kb/learn/induce.py); ``prior``: the weights' centre and pull (``Prior``; None: 0, no pull);
    ``nonpositive``: per arity, the conditions whose weights may only argue against a primitive (at most
    0: the prox of the L1 and that bound is the soft threshold clipped at 0)."""
    l1 = L1 if l1 is None else l1
    floor = THETA_MIN if theta_min is None else theta_min
    if floor <= 0:
        raise ValueError(f"theta_min must be positive (idle must mean that nothing fits), not {floor}")
    events = len(inst.idle)
    counted = np.zeros(events, bool)
    counted[inst.event[inst.gold]] = True
    counted |= inst.idle
    n = max(1, int(counted.sum()))
    keep = counted[inst.event]
    per_event = event_weights(inst, balance)
    x = {p: features[inst.arity[p]][inst.row[keep & (inst.primitive == p)]] for p in range(len(inst.primitives))}
    y = {p: inst.gold[keep & (inst.primitive == p)].astype(float) for p in range(len(inst.primitives))}
    ev = inst.event[keep]
    prim = inst.primitive[keep]
    weigh = per_event[ev]
    order = {p: np.flatnonzero(prim == p) for p in range(len(inst.primitives))}
    w0 = prior.weights if prior else tuple(np.zeros(x[p].shape[1]) for p in range(len(inst.primitives)))
    pull = prior.strength if prior else 0.0
    w = [a.copy() for a in w0]
    capped = [np.zeros(len(a), bool) if nonpositive is None else nonpositive[inst.arity[p]] for p, a in enumerate(w0)]
    theta = np.full(len(inst.primitives), floor)
    w_prev, theta_prev = [a.copy() for a in w], theta.copy()
    for step in range(1, steps + 1):
        mom = (step - 1) / (step + 2)
        v = [a + mom * (a - b) for a, b in zip(w, w_prev)]
        vt = theta + mom * (theta - theta_prev)
        s = np.zeros(len(ev))
        for p, at in order.items():
            s[at] = x[p] @ v[p] - vt[p]
        prob = _softmax_by_event(s, ev, events)
        w_prev, theta_prev = w, theta
        w, theta = [], vt.copy()
        for p, at in order.items():
            g = (prob[at] - y[p]) * weigh[at]
            grad = x[p].T @ g / n + L2 * v[p] + pull * (v[p] - w0[p])
            away = v[p] - RATE * grad - w0[p]
            shrunk = w0[p] + np.sign(away) * np.maximum(np.abs(away) - RATE * l1, 0.0)
            w.append(np.where(capped[p], np.minimum(shrunk, 0.0), shrunk))
            theta[p] = max(floor, vt[p] + RATE * g.sum() / n)
    return Model(inst.primitives, tuple(w), theta)


def instances(examples: dict[int, Examples], primitives: list[str], arities: dict[str, int],
              fitting: dict[str, np.ndarray]) -> Instances:
    """The instances of ``primitives`` at every labelled event: each binding of P's arity whose
    objects fit its slots (``fitting[P]``, over that arity's example rows)."""
    keys: dict[tuple[int, int], int] = {}
    idle: list[bool] = []
    cols: dict[str, list[np.ndarray]] = {"primitive": [], "event": [], "row": [], "gold": []}
    for ex in examples.values():  # every arity's rows list the same labelled events
        for c, k, label in zip(ex.chain, ex.k, ex.label):
            if (c, k) not in keys:
                keys[(c, k)] = len(keys)
                idle.append(label == IDLE)
    for p, name in enumerate(primitives):
        ex = examples[arities[name]]
        rows = np.flatnonzero(fitting[name])
        event = np.array([keys[(c, k)] for c, k in zip(ex.chain[rows], ex.k[rows])], int)
        cols["primitive"].append(np.full(len(rows), p))
        cols["event"].append(event)
        cols["row"].append(rows)
        cols["gold"].append(ex.positive[rows] & (ex.label[rows] == name))
    cat = {k: np.concatenate(v) if v else np.zeros(0, int) for k, v in cols.items()}
    return Instances(tuple(primitives), tuple(arities[p] for p in primitives), cat["primitive"].astype(int),
                     cat["event"].astype(int), cat["row"].astype(int), cat["gold"].astype(bool), np.array(idle, bool))
