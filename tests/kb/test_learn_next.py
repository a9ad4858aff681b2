"""The learned model of next: its targets are the next different phase, it is written as rules,
and the look-ahead reads it (never the current primitive again)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import domain_files
from kb.learn.following import following
from kb.scoring import credit
from kb.vocabulary import value_to_asp
from tests.kb.test_learn import planted  # noqa: F401  (the fixture)


def _chain(labels: list[dict]) -> dict:
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                        {"id": "table", "category": "table"}],
            "events": [{"k": k, "relations": [], "label": lab} for k, lab in enumerate(labels)]}


def test_the_targets_are_the_next_different_phase_with_its_context():
    doc = _chain(["approach", {"primitive": "approach", "args": ["hand", "cup"]},
                  {"primitive": "grasp", "args": ["hand", "cup"]}, "idle", "grasp"])
    doc["events"][0]["label"] = {"primitive": "approach", "args": ["hand", "cup"]}
    targets = following([parse_chain(doc)], frozenset({"grasp"}), {0: "table"})
    assert targets[(0, 0)] == targets[(0, 1)] == ("grasp", ("hand", "cup", "table"))
    assert (0, 2) not in targets      # an idle phase follows: nothing to predict
    assert (0, 4) not in targets      # the last phase


def test_the_learned_next_is_read_by_the_look_ahead(planted):  # noqa: F811
    out, _ = planted
    text = out.read_text()
    assert re.search(r"^next_bias\(lift, -?\d+\)\.$", text, re.M)
    assert re.search(r"^next_pre\(\w+, \w+, \d, \d, \w+, -?\d+\)\.$", text, re.M)
    kb = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    chain = parse_chain(json.loads(sorted(out.parent.glob("chain*.json"))[0].read_text()))
    reasoner, learned = Reasoner(kb), set(kb.library.learned)
    for k in range(1, len(chain.events)):
        d = reasoner.decide_event(chain, k, Options(horizon=1))
        assert d.next.primitive != d.current.primitive
        assert d.next.primitive in learned  # the model ranks its own primitives


def _lift_next_score(kb: KnowledgeBase, chain, k: int) -> float:
    """lift(hand, cup, table)'s score as `next` ranks it at event k (next or among its runners-up)."""
    d = Reasoner(kb).decide_event(chain, k, Options(horizon=1, top_k=50))
    (score,) = [i.score for i in [d.next, *(d.next_alternatives or [])]
                if i.primitive == "lift" and i.args == ["hand", "cup", "table"]]
    return score


def test_next_reads_the_state_before_and_the_transition_as_the_model_weighs_them(planted, tmp_path):  # noqa: F811
    """A next_before weight counts W times the relation's confidence in S_k-1, a next_change weight
    W times the product of the two confidences (permille, integer division): the score of `next`
    moves by exactly that, at step 1."""
    out, _ = planted
    doc = json.loads(sorted(out.parent.glob("chain*.json"))[0].read_text())
    chain = parse_chain(doc)
    base = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    reasoner = Reasoner(base)
    k = next(k for k in range(1, len(chain.events))
             if reasoner.decide_event(chain, k, Options(horizon=1)).current.primitive != "lift")

    def rel(at: int, a: str, b: str, ty: str) -> tuple[str, int]:
        """The relation's value and its confidence as scored (kb.scoring, the default scoring)."""
        relations = [r for r in doc["events"][at]["relations"] if r["value"] != "unk" and r["confidence"] > 0]
        scored = credit([round(1000 * r["confidence"]) for r in relations])
        (i,) = [i for i, r in enumerate(relations) if (r["type"], r["subject"], r["object"]) == (ty, a, b)]
        return relations[i]["value"], scored[i]

    (v0, c0), (v1, c1) = rel(k - 1, "cup", "table", "ssr"), rel(k, "cup", "table", "ssr")
    was, conf = rel(k - 1, "hand", "cup", "contact")
    extra = tmp_path / "more.lp"
    extra.write_text(f"next_before(lift, contact, 1, 2, {value_to_asp(was)}, 517).\n"
                     f"next_change(lift, ssr, 2, 3, {value_to_asp(v0)}, {value_to_asp(v1)}, 713).\n")
    more = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out, extra])
    expected = (517 * conf // 1000 + 713 * (c0 * c1 // 1000) // 1000) / 1000
    assert _lift_next_score(more, chain, k) - _lift_next_score(base, chain, k) == pytest.approx(expected, abs=1e-9)


def test_an_unsure_current_leaves_its_weight_out_of_next(planted, tmp_path):  # noqa: F811
    """With a trust margin no current reaches (next_trust/1), step 1 ranks without next_after's weight
    after the decided current: lift's score falls by exactly that weight."""
    out, _ = planted
    text = out.read_text()
    chain = parse_chain(json.loads(sorted(out.parent.glob("chain*.json"))[0].read_text()))
    base = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    after = {m[0]: int(m[1]) for m in re.findall(r"^next_after\((\w+), lift, (-?\d+)\)\.$", text, re.M)}
    k, current = next((k, c) for k in range(1, len(chain.events))
                      if (c := Reasoner(base).decide_event(chain, k, Options(horizon=1)).current.primitive) != "lift"
                      and after.get(c))
    unsure = tmp_path / "unsure.lp"
    unsure.write_text("next_trust(1000000).\n")
    gated = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out, unsure])
    drop = _lift_next_score(base, chain, k) - _lift_next_score(gated, chain, k)
    assert drop == pytest.approx(after[current] / 1000, abs=1e-9)


def test_a_next_target_weight_counts_where_slot_2_is_of_its_category(planted, tmp_path):  # noqa: F811
    """next_target(P, C, W): P's next score moves by exactly W (permille) where the object in its slot 2
    is of category C, and not at all for another category."""
    out, _ = planted
    chain = parse_chain(json.loads(sorted(out.parent.glob("chain*.json"))[0].read_text()))
    base = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    k = next(k for k in range(1, len(chain.events))
             if Reasoner(base).decide_event(chain, k, Options(horizon=1)).current.primitive != "lift")
    extra = tmp_path / "target.lp"
    extra.write_text("next_target(lift, cup, 431).\nnext_target(lift, plate, 977).\n")
    more = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out, extra])
    assert _lift_next_score(more, chain, k) - _lift_next_score(base, chain, k) == pytest.approx(0.431, abs=1e-9)


def test_the_next_model_learns_what_follows_from_the_objects_category():
    """Two kinds of demonstration with the same relations: after approaching a drawer comes open, after
    approaching a cup grasp. Only the target's category tells them apart, and the model weighs it."""
    from kb.learn.examples import collect
    from kb.learn.following import fit_next

    def demo(target: str, then: str) -> dict:
        doc = _chain([{"primitive": "approach", "args": ["hand", target]},
                      {"primitive": "approach", "args": ["hand", target]},
                      {"primitive": then, "args": ["hand", target]}])
        doc["objects"][1] = {"id": target, "category": target}
        for e in doc["events"]:
            e["relations"] = [{"type": "contact", "subject": "hand", "object": target, "value": "N", "confidence": 0.9},
                              {"type": "dsr", "subject": "hand", "object": target, "value": "getting_close",
                               "confidence": 0.9}]
        return doc

    chains = [parse_chain(demo(*d)) for d in [("drawer", "open"), ("cup", "grasp")] * 3]
    arities = {"approach": 2, "open": 2, "grasp": 2}
    examples = {2: collect(chains, 2, frozenset({"hand"}), arities, True, frozenset(), frozenset(), "relative",
                           frozenset())}
    every = {p: np.ones(len(examples[2].label), bool) for p in arities}
    targets = following(chains, frozenset(), {})
    on = fit_next(examples, sorted(arities), arities, every, targets, target=True)
    off = fit_next(examples, sorted(arities), arities, every, targets, target=False)
    assert on.target[("open", "drawer")] > on.target.get(("open", "cup"), 0)
    assert on.target[("grasp", "cup")] > on.target.get(("grasp", "drawer"), 0)
    assert not off.target
