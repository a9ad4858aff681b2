"""The learned file's arithmetic: on the training chains the rules score every learned candidate
as the fitted model does (conditions, changes, history, affordances, threshold), and an affordance weight
argues only against a primitive."""

from __future__ import annotations

import functools
import json
from itertools import permutations
from pathlib import Path

import clingo
import numpy as np
import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import domain_files
from kb.learn.examples import affordances_of, history_of, state_of
from kb.learn.induce import fits
from kb.learn.model import Instances, fit
from kb.reasoner import MAX_TOP_K
from kb.vocabulary import value_from_asp
from tests.kb.test_learn import planted  # noqa: F401  (the fixture)

# ---- the rules decide as the fitted model scores ------------------------------------------------------

def _model_margins(kb: KnowledgeBase, chain, k: int) -> dict[tuple[str, tuple[str, ...]], tuple[int, int]]:
    """Per learned instance (of objects that fit its slots), its weighted sum X and its margin over
    2T, in decide.lp's integer units, computed from the learned weights alone."""
    lib, su = kb.library, int(kb.library.constants["sigma_unit"])
    receiving = frozenset(c for c, f in lib.category_affordances.items() if f.get("receiving", 0) >= 500)
    category = {o.id: o.category for o in chain.objects}
    before, now = state_of(chain, max(0, k - 1)), state_of(chain, k)
    ids = [o.id for o in chain.objects]
    changes, affords, against, histories = _changes(kb), _affords(kb), _against(kb), _histories(kb)
    earlier = history_of(chain, k)
    afforded = affordances_of(chain, lib.category_affordances)
    out = {}
    for p in lib.learned:
        slots = lib.signatures[p]
        conds = [(ph, (ty, i, j, value_from_asp(v, ty)), w) for (q, ph, (ty, i, j, v)), w in lib.weights.items()
                 if q == p]
        conds += [(ph, c, -w) for (q, ph, c), w in against.items() if q == p]
        for args in permutations(ids, len(slots)):
            cats = tuple(category[a] for a in args)
            if "manipulator" not in lib.category_roles.get(cats[0], ()) or \
                    not fits(cats, slots, lib.category_roles, receiving):
                continue
            x = 0
            for ph, (ty, i, j, v), w in conds:
                held = (before if ph == "pre" else now).get((ty, args[i - 1], args[j - 1]))
                if held is not None and held[0] == v:
                    x += round(held[1] * 1000) * int(su * w / 1000)
            for (q, ty, i, j, v0, v1), w in changes.items():
                if q != p:
                    continue
                was, held = before.get((ty, args[i - 1], args[j - 1])), now.get((ty, args[i - 1], args[j - 1]))
                if was is not None and held is not None and (was[0], held[0]) == (v0, v1):
                    x += round(was[1] * 1000) * round(held[1] * 1000) // 1000 * int(su * w / 1000)
            for (q, ty, i, j, v), w in histories.items():
                held_then = earlier.get((ty, args[i - 1], args[j - 1], v)) if q == p else None
                if held_then is not None:
                    x += round(held_then * 1000) * int(su * w / 1000)
            for (q, i, f), w in affords.items():
                if q == p and f in afforded[args[i - 1]]:
                    x += afforded[args[i - 1]][f] * int(su * w / 1000)
            out[(p, args)] = (x, x - 2 * lib.threshold(p) * su)
    return out


@functools.cache
def _derived(files: tuple[Path, ...]) -> dict[str, list]:
    """The arguments of what library.lp derives from a learned file (against/7, change_weight/7,
    history_weight/6, afford_weight/4), the files grounded once."""
    ctl = clingo.Control(["--warn=none"])
    for f in files:
        ctl.load(str(f))
    ctl.ground([("base", [])])
    return {name: [a.symbol.arguments for a in ctl.symbolic_atoms.by_signature(name, arity)]
            for name, arity in (("against", 7), ("change_weight", 7), ("history_weight", 6),
                                                     ("afford_weight", 4))}


def _against(kb: KnowledgeBase) -> dict[tuple[str, str, tuple], int]:
    """against/7: the learned conditions of negative weight."""
    return {(str(p), str(ph), (str(ty), i.number, j.number, value_from_asp(str(v), str(ty)))): w.number
            for p, ph, ty, i, j, v, w in _derived(tuple(kb.files))["against"]}


def _affords(kb: KnowledgeBase) -> dict[tuple[str, int, str], int]:
    """afford_weight/4: the learned affordance weights."""
    return {(str(p), i.number, str(f)): w.number for p, i, f, w in _derived(tuple(kb.files))["afford_weight"]}


def _histories(kb: KnowledgeBase) -> dict[tuple[str, str, int, int, str], int]:
    """history_weight/6: the learned history conditions and their weights."""
    return {(str(p), str(ty), i.number, j.number, value_from_asp(str(v), str(ty))): w.number
            for p, ty, i, j, v, w in _derived(tuple(kb.files))["history_weight"]}


def _changes(kb: KnowledgeBase) -> dict[tuple[str, str, int, int, str, str], int]:
    """change_weight/7: the learned change conditions and their weights."""
    return {(str(p), str(ty), i.number, j.number, value_from_asp(str(v0), str(ty)), value_from_asp(str(v1), str(ty))):
            w.number for p, ty, i, j, v0, v1, w in _derived(tuple(kb.files))["change_weight"]}


def test_the_rules_decide_as_the_fitted_model_scores(planted):  # noqa: F811
    """On the training chains: every learned candidate the rules score, they score as the model
    does (weights and threshold as written), and the best learned one is the model's argmax."""
    out, _ = planted
    kb = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    reasoner, su = Reasoner(kb), int(kb.library.constants["sigma_unit"])
    compared = 0
    for file in sorted(out.parent.glob("chain*.json"))[:4]:
        chain_ = parse_chain(json.loads(file.read_text()))
        for k in range(1, len(chain_.events)):
            d = reasoner.decide_event(chain_, k, Options(horizon=1, top_k=MAX_TOP_K))
            margins = _model_margins(kb, chain_, k)
            ranked = [(i.primitive, tuple(i.args), i.score) for i in (d.current, *d.alternatives)
                      if i.primitive in kb.library.learned]
            for p, args, score in ranked:  # a learned primitive has no cue: its score is X / 2
                # the rules halve X in integers and the answer rounds to 4 decimals: one in the last place
                expected = margins[(p, args)][0] / 2 / (1000 * su)
                assert score == pytest.approx(expected, abs=1.01e-4), (file.name, k, p, args)
            feasible = {key: m for key, m in margins.items() if m[1] >= 0}
            assert {(p, a) for p, a, _ in ranked} <= set(feasible)
            if ranked:
                best = max(m for _, m in feasible.values())
                assert margins[ranked[0][:2]][1] == best, (file.name, k)
                compared += 1
    assert compared >= 10


def test_an_affordance_weight_only_argues_against_a_primitive():
    """Where only the labelled binding's object affords F, a free weight on F is positive; the
    learner's (nonpositive) is not: what an object affords never makes an instance feasible alone."""
    rows = 80  # 40 events, two bindings each, relations alike; the gold one's object affords F
    features = {2: np.array([[1.0, 1.0 - r % 2] for r in range(rows)], np.float32)}
    inst = Instances(("p",), (2,), np.zeros(rows, int), np.arange(rows) // 2, np.arange(rows),
                     np.arange(rows) % 2 == 0, np.zeros(rows // 2, bool))
    free = fit(inst, features)
    capped = fit(inst, features, nonpositive={2: np.array([False, True])})
    assert free.weights[0][1] > 0.1 and capped.weights[0][1] <= 0
    assert capped.weights[0][0] > 0  # the relation still argues for p


def test_an_affordance_weight_lowers_the_score_by_the_strength_it_is_worth(planted, tmp_path):  # noqa: F811
    """afford(lift, 2, graspable, W) costs lift(hand, cup, table) exactly W times the cup's graspable
    prior (decide.lp's integer units), and nothing else of it changes."""
    out, _ = planted
    extra = tmp_path / "afford.lp"
    extra.write_text("afford(lift, 2, graspable, -3000).\n")
    base = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    against = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out, extra])
    su = int(base.library.constants["sigma_unit"])
    strength = base.library.category_affordances["cup"]["graspable"]
    options = Options(horizon=1, top_k=MAX_TOP_K)

    def lift_scores(kb: KnowledgeBase, chain_) -> dict[int, float]:
        out = {}
        for k in range(1, len(chain_.events)):
            d = Reasoner(kb).decide_event(chain_, k, options)
            for i in (d.current, *d.alternatives):
                if i.primitive == "lift" and tuple(i.args) == ("hand", "cup", "table"):
                    out[k] = i.score
        return out

    chain_ = parse_chain(json.loads((out.parent / "chain0.json").read_text()))
    before, after = lift_scores(base, chain_), lift_scores(against, chain_)
    assert before, "lift is a candidate somewhere in chain0"
    cost = strength * int(su * -3000 / 1000) / 2 / (1000 * su)
    for k, score in after.items():
        assert score == pytest.approx(before[k] + cost, abs=1.01e-4), k
    assert len(after) <= len(before)  # lowered below its threshold at some events: no longer feasible there
