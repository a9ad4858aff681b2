"""Labelled chains as examples: per labelled event and argument binding, which conditions held.

A candidate condition is (phase, type, slot i, slot j, value) with i < j over the slots of a
primitive, read as the rules read it (kb/rules/state.lp): contact and dsr hold for both orders of
a pair, an ssr value implies its converse for the other order unless that order is given, UNK
never holds. Its feature on an example is the confidence with which it held (0 where it did not):
the pre-condition in the state before the event (the event itself at k = 0, as state.lp does), the
post-condition in the event's own state. A *change* condition (phase ``change``, value
``(v0, v1)``) is the transition of one relation: Ty(i, j) was v0 before and is v1 after (v0 = v1:
it stayed), the core of an eSEC event, which a sum over pre and post separately cannot express;
its feature is the product of the two confidences, in permille as kb/rules/decide.lp computes it
(W0 * W1 / 1000, integer division). An *affordance* condition (phase ``afford``, type F, slots
i = j, value ``""``) is what the object in slot i affords: its feature is the prior strength of
affordance F (kb/rules/affordances.lp: the object's own ``affordances`` where given, else its
category's), in thousandths, so that the model can learn what a primitive is not done to (open: not
to a puck) from what the objects afford rather than from their categories, which an unseen task
does not share. Its weight is at most 0 (kb/learn/induce.py): what an object affords argues
against a primitive, never makes one feasible alone. A *history* condition (phase ``history``) is
a relation value that held at some event before the state before (events 0..k-2, the chain so far:
nothing touched yet before an approach, a release before a retreat): its feature is the highest
confidence it held with there, scored as the rules score that summary (kb/rules/state.lp,
held_earlier/5; ``history_of``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations, permutations

import numpy as np

from kb.facts import past_of, permille
from kb.schema import EventChain, SymbolTable, category_constant
from kb.scoring import DEFAULT_SCORING, credit
from kb.vocabulary import RELATION_VALUES, SSR_CONVERSE, SYMMETRIC_TYPES

PHASES = ("pre", "post")
CHANGE = "change"
AFFORD = "afford"
HISTORY = "history"
Value = str | tuple[str, str]               # a relation's value; a change condition's (before, after)
Condition = tuple[str, str, int, int, Value]  # (phase, type, slot i, slot j, value)
State = dict[tuple[str, str, str], tuple[str, float]]


def _converse(ty: str, value: str) -> str | None:
    """The value of (b, a) that ``value`` of (a, b) implies, as kb/rules/state.lp's converse/3."""
    return value if ty in SYMMETRIC_TYPES else SSR_CONVERSE.get(value)


def candidate_conditions(arity: int, changes: bool = True, affordances: tuple[str, ...] = (),
                         history: bool = False) -> list[Condition]:
    """Every condition a primitive of ``arity`` slots may have: one per phase, type, pair, value
    (and with ``changes`` one per type, pair and pair of values, the change conditions; one per
    object slot after the manipulator's and name of ``affordances``, the affordance conditions; with
    ``history`` one per type, pair and value, the history conditions)."""
    pairs = list(combinations(range(1, arity + 1), 2))
    known = {ty: [v for v in values if v != "UNK"] for ty, values in RELATION_VALUES.items()}
    out: list[Condition] = [(ph, ty, i, j, v) for ph in PHASES for i, j in pairs for ty in known for v in known[ty]]
    if changes:
        out += [(CHANGE, ty, i, j, (v0, v1)) for i, j in pairs for ty in known for v0 in known[ty] for v1 in known[ty]]
    out += [(AFFORD, f, i, i, "") for i in range(2, arity + 1) for f in affordances]
    if history:
        out += [(HISTORY, ty, i, j, v) for i, j in pairs for ty in known for v in known[ty]]
    return out


def affordances_of(chain: EventChain, priors: dict[str, dict[str, int]]) -> dict[str, dict[str, int]]:
    """Per object of ``chain``, what it affords and how strongly (permille), as kb/rules/affordances.lp
    derives affords/3: the object's own ``affordances`` where given, else its category's prior
    (``priors``: category constant -> affordance -> permille, the library's category_affordances)."""
    out = {}
    for o in chain.objects:
        own = {name: permille(p) for name, p in (o.affordances or {}).items()}
        out[o.id] = priors.get(category_constant(o.category), {}) | own
    return out


def state_of(chain: EventChain, k: int, scoring: str = DEFAULT_SCORING) -> State:
    """The relations of event ``k`` completed as state.lp completes them: (type, a, b) -> (value,
    confidence), the confidence as the rules score it (kb.scoring, ``scoring``; ``paper``: as given)."""
    state: State = {}
    given = {(r.type, r.subject, r.object) for r in chain.events[k].relations}
    if scoring == "paper":
        observed = [r for r in chain.events[k].relations if r.value != "UNK" and r.confidence > 0]
        confidences = [r.confidence for r in observed]
    else:  # permille, as the facts give them (kb/facts.py), then state.lp's holds/6 (credit_scale/3)
        observed = [r for r in chain.events[k].relations if r.value != "UNK" and permille(r.confidence) > 0]
        confidences = [w / 1000 for w in credit([permille(r.confidence) for r in observed], scoring)]
    for r, confidence in zip(observed, confidences):
        state[(r.type, r.subject, r.object)] = (r.value, confidence)
        converse = _converse(r.type, r.value)
        if converse is not None and (r.type, r.object, r.subject) not in given:
            state[(r.type, r.object, r.subject)] = (converse, confidence)
    return state


def history_of(chain: EventChain, k: int, scoring: str = DEFAULT_SCORING
               ) -> dict[tuple[str, str, str, str], float]:
    """What held before the state before event ``k`` (kb.facts.past_of: each value observed at
    events 0..k-2, its highest confidence), completed and scored as kb/rules/state.lp's
    held_earlier/5 does: (type, a, b, value) -> confidence; several values of a pair may have held."""
    past = past_of(chain, k)
    scored = credit(list(past.values()), scoring)
    given = {(a, b) for (ty, a, b, _) in past if ty == "ssr"}
    out: dict[tuple[str, str, str, str], float] = {}
    for (ty, a, b, v), w in zip(past, scored):
        found = [((ty, a, b, v), w)]
        converse = _converse(ty, v)
        if converse is not None and not (ty == "ssr" and (b, a) in given):
            found.append(((ty, b, a, converse), w))
        for key, c in found:
            out[key] = max(out.get(key, 0.0), c / 1000)
    return out


@dataclass(frozen=True)
class Examples:
    """Every (labelled event, binding) of one arity, struct of arrays.

    ``features[n, c]`` is the confidence with which condition ``conditions[c]`` held on example n;
    ``label[n]`` the event's label, ``positive[n]`` whether the binding is the label's own arguments,
    ``in_context[n]`` whether its last object is its chain's context (``context_of``): a widened
    primitive is bound only so, in training as by the rules (kb/rules/roles.lp, ``fills(O, context)``).
    """

    arity: int
    conditions: list[Condition]
    features: np.ndarray          # (N, C) float32
    label: np.ndarray             # (N,) str
    positive: np.ndarray          # (N,) bool
    chain: np.ndarray             # (N,) int: which chain
    k: np.ndarray                 # (N,) int: which event
    in_context: np.ndarray        # (N,) bool: the binding's last object is the chain's context
    args: list[tuple[str, ...]] = field(default_factory=list)
    categories: list[tuple[str, ...]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = len(self.label)
        if self.features.shape != (n, len(self.conditions)):
            raise ValueError(f"features {self.features.shape} for {n} examples and {len(self.conditions)} conditions")
        if not (len(self.positive) == len(self.chain) == len(self.k) == len(self.in_context) == len(self.args) == n):
            raise ValueError("examples' arrays differ in length")


def bindings(chain: EventChain, arity: int, manipulators: frozenset[str]) -> list[tuple[str, ...]]:
    """Argument tuples of distinct objects, a manipulator (by category) first where the chain has one."""
    ids = [o.id for o in chain.objects]
    first = [o.id for o in chain.objects if o.category in manipulators] or ids
    return [b for b in permutations(ids, arity) if b[0] in first]


def context_of(chain: EventChain, supports: frozenset[str], fixtures: frozenset[str] = frozenset()) -> str | None:
    """The object a widened primitive's context slot is bound to in ``chain``: of its objects of a
    support category (``supports``, category constants), the first of a fixture category
    (``fixtures``: the table, not a plate on it), else the first, in the order of the solver's
    constants; where none is of a support category, the first that something rests on at some event
    (ssr on and contact T: a support by behaviour); None where the chain has none. kb/rules/roles.lp's
    context/1 is the same object, so the rules bind the slot as the examples did."""
    table = SymbolTable.of(chain)
    of_support = [o.id for o in chain.objects if category_constant(o.category) in supports]
    fixed = [o for o in of_support if category_constant(chain.object(o).category) in fixtures]
    if not of_support:
        states = [state_of(chain, k) for k in range(len(chain.events))]
        of_support = sorted({o for state in states for (ty, x, o), (v, _) in state.items()
                             if ty == "ssr" and v == "on" and state.get(("contact", x, o), ("",))[0] == "T"})
    return min(fixed or of_support, key=table.to_asp.__getitem__, default=None)


def collect(chains: list[EventChain], arity: int, manipulators: frozenset[str],
            arities: dict[str, int], changes: bool = True, widened: frozenset[str] = frozenset(),
            supports: frozenset[str] = frozenset(), scoring: str = DEFAULT_SCORING,
            fixtures: frozenset[str] = frozenset(), affordances: dict[str, dict[str, int]] | None = None,
            history: bool = False) -> Examples:
    """The examples of one arity over the labelled events of ``chains``. A label without
    arguments (or with another number of them) makes no positive example of this arity. A
    primitive of ``widened`` has a context slot after its labels' two arguments: the chain's
    support (``context_of``, of ``supports`` and ``fixtures``), so that its conditions may speak of how
    the target stands to it.
    ``scoring``: how the features' confidences are scored (kb.scoring, as the rules will score them).
    ``affordances``: the domain's affordance priors by category (the library's category_affordances);
    where given, the affordance conditions of every name they hold are candidates too. ``history``:
    the history conditions too."""
    names = tuple(sorted({f for fs in affordances.values() for f in fs})) if affordances is not None else ()
    conditions = candidate_conditions(arity, changes, names, history)
    index = {c: n for n, c in enumerate(conditions)}
    rows, labels, positive, which, ks, in_context, args, cats = [], [], [], [], [], [], [], []
    for c, chain in enumerate(chains):
        category = {o.id: o.category for o in chain.objects}
        states = [state_of(chain, k, scoring) for k in range(len(chain.events))]
        tuples = bindings(chain, arity, manipulators)
        context = context_of(chain, supports, fixtures)
        afforded = affordances_of(chain, affordances or {})
        for k, event in enumerate(chain.events):
            if event.label is None:
                continue
            before, now = states[max(0, k - 1)], states[k]
            earlier = history_of(chain, k, scoring) if history else {}
            own = tuple(event.label.args or ())
            if event.label.primitive in widened and len(own) == 2 and context is not None and context not in own:
                own = (*own, context)
            for b in tuples:
                row = np.zeros(len(conditions), np.float32)
                for i, j in combinations(range(1, arity + 1), 2):
                    for ty in RELATION_VALUES:
                        was, held = before.get((ty, b[i - 1], b[j - 1])), now.get((ty, b[i - 1], b[j - 1]))
                        if was is not None:
                            row[index[("pre", ty, i, j, was[0])]] = was[1]
                        if held is not None:
                            row[index[("post", ty, i, j, held[0])]] = held[1]
                        if changes and was is not None and held is not None:
                            row[index[(CHANGE, ty, i, j, (was[0], held[0]))]] = \
                                (round(was[1] * 1000) * round(held[1] * 1000) // 1000) / 1000
                for (ty, x, y, v), w in earlier.items():
                    if x in b and y in b and (i := b.index(x) + 1) < (j := b.index(y) + 1):
                        row[index[(HISTORY, ty, i, j, v)]] = w
                for i in range(2, arity + 1):
                    for f, w in afforded[b[i - 1]].items():
                        if (AFFORD, f, i, i, "") in index:
                            row[index[(AFFORD, f, i, i, "")]] = w / 1000
                rows.append(row)
                labels.append(event.label.primitive)
                positive.append(b == own and arities.get(event.label.primitive) == arity)
                which.append(c)
                ks.append(k)
                in_context.append(context is not None and b[-1] == context)
                args.append(b)
                cats.append(tuple(category[o] for o in b))
    features = np.stack(rows) if rows else np.zeros((0, len(conditions)), np.float32)
    return Examples(arity, conditions, features, np.array(labels, dtype=object), np.array(positive, bool),
                    np.array(which, int), np.array(ks, int), np.array(in_context, bool), args, cats)
