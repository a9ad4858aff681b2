"""A learned model of `next`: which primitive the demonstrator performs after the current one.

`next` at event k is the next *different* phase of the demonstration, started from the state S_k
the current step has reached, by a primitive other than the current one. It is fitted as its own
conditional logit (kb/learn/model.py), over every binding u(b) of every learned primitive u other
than the event's own label, at every labelled event that has a following phase:

    s(u, b | S_k-1, S_k, P0) = sum_c w_u,c f_c(S_k-1, S_k, b) + a(P0, u) - beta_u

f_c the confidence with which condition c holds on b (NEXT_PHASES: relation c, a type, pair of
u's slots and value, in S_k, the state reached; in S_k-1, the state before; and its transition
S_k-1 -> S_k, the product of the two confidences, as kb/learn/examples.py collects them), a(P0, u)
the weight of u following P0 (the primitive decided at k: a bigram fitted jointly with the state,
so that the state only has to tell apart what the label sequence leaves open) and beta_u u's
bias. The answer is the label of the next phase with its own arguments. The transition says what
just happened on u's own objects, so it survives a wrongly decided current, which brings the
wrong a(P0, u); for the same reason every training event is also shown with P0 blanked
(NEXT_BLANKED), so that the state weights rank the next phase on their own too. Written as
next_pre/6 (S_k), next_before/6 (S_k-1), next_change/7, next_after/3, next_bias/2 (permille) and
next_trust/1 (NEXT_TRUST, where set), read by kb/rules/lookahead.lp: with them, the look-ahead's
step ranks the learned primitives by this score and nothing else (the current model's weights
describe the transition *into* a phase, not which one comes next). Choices: leave-one-seed-out on
the train seeds through the real reasoner (README, "Learning the library from demonstrations").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kb.learn.examples import Condition, Examples
from kb.learn.model import Instances, fit
from kb.schema import EventChain, category_constant
from kb.vocabulary import IDLE

#: the price of a state condition or transition weight in the next model (chosen by leave-one-seed-out)
L1_NEXT = 0.001
#: the condition phases the next model reads (kb/learn/examples.py): "post" the state S_k reached,
#: "pre" the state S_k-1 before it, "change" the transition S_k-1 -> S_k on the binding
NEXT_PHASES: tuple[str, ...] = ("post", "pre", "change")
#: whether the next model has a weight per preceding primitive (the decided current at inference)
NEXT_AFTER = True
#: whether every training event is also shown with its preceding primitive blanked (all its
#: indicators 0), so that the state weights alone must rank the next phase too: at inference the
#: preceding primitive is the decided current, wrong where recognition is
NEXT_BLANKED = True
#: the trust margin (permille of a decision score): where another primitive ranks within it of the
#: decided current, `next` ranks without the weight after the current (kb/rules/lookahead.lp); 0: always with it
NEXT_TRUST = 0
#: the next model's class balance (kb.learn.model.event_weights' exponent; 0: every event alike)
NEXT_BALANCE = 0.0
#: whether the next model has a weight per primitive and category of the object in its slot 2 (what
#: it is done to: after approaching a drawer's handle comes open, after approaching a puck grasp);
#: a category no training chain has gets none. Measured, not adopted (README, "The next model"):
#: leave-one-seed-out next +4.3 points, leave-one-task-out -4.3: the category stands in for the task
NEXT_TARGET = False


@dataclass(frozen=True)
class NextModel:
    """Per learned primitive its state weights (over ``conditions`` of its arity), its weights per
    preceding primitive, and its bias; all permille."""

    primitives: tuple[str, ...]
    conditions: dict[int, list[Condition]]
    state: tuple[np.ndarray, ...]
    after: dict[tuple[str, str], int]
    bias: tuple[int, ...]
    trust: int = 0  # next_trust/1 (NEXT_TRUST)
    #: (primitive, category constant of its slot-2 object) -> weight (next_target/3, NEXT_TARGET)
    target: dict[tuple[str, str], int] = field(default_factory=dict)


def following(chains: list[EventChain], widened: frozenset[str], context: dict[int, str | None]
              ) -> dict[tuple[int, int], tuple[str, tuple[str, ...]]]:
    """(chain, k) -> the next different label after event k's and its arguments (widened ones with
    their context slot), for every labelled event that has one."""
    out = {}
    for c, chain in enumerate(chains):
        labels = [e.label for e in chain.events]
        for k, here in enumerate(labels):
            if here is None:
                continue
            later = next((x for x in labels[k + 1:] if x is not None and x.primitive != here.primitive), None)
            if later is None or later.primitive == IDLE:
                continue
            args = tuple(later.args or ())
            if later.primitive in widened and len(args) == 2 and context.get(c) not in (None, *args):
                args = (*args, str(context[c]))
            out[(c, k)] = (later.primitive, args)
    return out


def fit_next(examples: dict[int, Examples], primitives: list[str], arities: dict[str, int],
             fitting: dict[str, np.ndarray], targets: dict[tuple[int, int], tuple[str, tuple[str, ...]]],
             l1: float | None = None, phases: tuple[str, ...] | None = None, after: bool | None = None,
             target: bool | None = None) -> NextModel:
    """The model of the module doc: instances are the example rows (bindings at labelled events)
    of each primitive's arity at events with a following phase, the event's own label left out;
    ``l1``, ``phases``, ``after``, ``target``: None for L1_NEXT, NEXT_PHASES, NEXT_AFTER, NEXT_TARGET."""
    l1 = L1_NEXT if l1 is None else l1
    phases = NEXT_PHASES if phases is None else phases
    after = NEXT_AFTER if after is None else after
    target = NEXT_TARGET if target is None else target
    before = [IDLE, *primitives] if after else []
    keys = {key: n for n, key in enumerate(sorted(targets))}
    cols: dict[str, list[np.ndarray]] = {"primitive": [], "event": [], "row": [], "gold": []}
    state_cols = {a: np.array([c[0] in phases for c in ex.conditions], bool) for a, ex in examples.items()}
    slot2 = {a: np.array([category_constant(c[1]) for c in ex.categories], dtype=object) for a, ex in examples.items()}
    kinds = sorted({c for a in examples for c in slot2[a]}) if target else []
    features = {}
    for a, ex in examples.items():  # columns: the state's conditions, slot 2's category, the primitive before
        onehot = (ex.label[:, None] == np.array(before, dtype=object)[None, :]).astype(np.float32)
        of_kind = (slot2[a][:, None] == np.array(kinds, dtype=object)[None, :]).astype(np.float32)
        features[a] = np.hstack([ex.features[:, state_cols[a]], of_kind.reshape(len(ex.label), len(kinds)),
                                 onehot.reshape(len(ex.label), len(before))])
    for p, name in enumerate(primitives):
        ex = examples[arities[name]]
        event = np.array([keys.get((c, k), -1) for c, k in zip(ex.chain, ex.k)], int)
        rows = np.flatnonzero(fitting[name] & (event >= 0) & (ex.label != name))
        gold = np.array([targets[(ex.chain[r], ex.k[r])] == (name, ex.args[r]) for r in rows], bool)
        cols["primitive"].append(np.full(len(rows), p))
        cols["event"].append(event[rows])
        cols["row"].append(rows)
        cols["gold"].append(gold)
    cat = {k: np.concatenate(v) for k, v in cols.items()}
    events = len(keys)
    if NEXT_BLANKED and before:  # a copy of every event, its rows' indicators 0, as events of their own
        rows_of = {a: len(ex.label) for a, ex in examples.items()}
        features = {a: np.vstack([f, np.hstack([f[:, :-len(before)], np.zeros((len(f), len(before)), f.dtype)])])
                    for a, f in features.items()}
        arity = np.array([arities[primitives[p]] for p in cat["primitive"]], int)
        cat = {"primitive": np.tile(cat["primitive"], 2), "gold": np.tile(cat["gold"], 2),
               "event": np.concatenate([cat["event"], cat["event"] + events]),
               "row": np.concatenate([cat["row"], cat["row"] + np.array([rows_of[a] for a in arity], int)])}
        events *= 2
    inst = Instances(tuple(primitives), tuple(arities[p] for p in primitives), cat["primitive"].astype(int),
                     cat["event"].astype(int), cat["row"].astype(int), cat["gold"].astype(bool),
                     np.zeros(events, bool))
    model = fit(inst, features, l1=l1, balance=NEXT_BALANCE)
    state: list[np.ndarray] = []
    follow: dict[tuple[str, str], int] = {}
    on_kind: dict[tuple[str, str], int] = {}
    bias: list[int] = []
    for p, name in enumerate(primitives):
        n = int(state_cols[arities[name]].sum())
        w = np.round(1000 * model.weights[p]).astype(int)
        state.append(w[:n])
        on_kind |= {(name, kind): int(x) for kind, x in zip(kinds, w[n:n + len(kinds)]) if x}
        follow |= {(p0, name): int(x) for p0, x in zip(before, w[n + len(kinds):]) if x}
        bias.append(round(1000 * model.theta[p]))
    conditions = {a: [c for c, s in zip(ex.conditions, state_cols[a]) if s] for a, ex in examples.items()}
    return NextModel(tuple(primitives), conditions, tuple(state), follow, tuple(bias), NEXT_TRUST if before else 0,
                     on_kind)
