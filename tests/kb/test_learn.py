"""kb learn: a planted condition set recovered from noisy labelled chains, the learned file decided,
explained and run by plain clingo like a hand-written one, and bad input refused with nothing written."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.facts import decision_facts
from kb.knowledge import check_files, domain_files
from kb.learn import learn_files
from kb.learn.examples import context_of
from kb.reasoner import solve_event
from kb.schema import SymbolTable, category_constant
from kb.vocabulary import RELATION_VALUES, value_from_asp
from service.cli import main
from tests.kb.scenarios import SCENES, VARIANTS, chain, instance

#: lift(hand, cup, table) as planted: (phase, type, slot i, slot j, value)
PLANTED = {("pre", "dsr", 1, 2, "getting_close"), ("pre", "ssr", 2, 3, "on"),
           ("post", "dsr", 2, 3, "moving_apart"), ("post", "ssr", 1, 2, "above")}
PAIRS = (("hand", "cup"), ("cup", "table"), ("hand", "table"))
SLOTS = {(1, 2): 0, (2, 3): 1, (1, 3): 2}


def _planted_chain(rng: np.random.Generator, events: int = 12, noise: float = 0.1) -> dict:
    """Random relations, except that the events labelled lift (odd k, half of them) satisfy the
    planted conditions; a share ``noise`` of those has one planted relation scrambled, and of the
    labels one in twenty is swapped."""
    states = [{(ty, pair): (str(rng.choice([v for v in vals if v != "UNK"])), float(rng.uniform(0.7, 1.0)))
               for ty, vals in RELATION_VALUES.items() for pair in PAIRS} for _ in range(events)]
    labels = ["approach"] * events
    for k in range(1, events, 2):
        if rng.random() < 0.5:
            continue
        labels[k] = "lift"
        for phase, ty, i, j, v in PLANTED:
            at = k - 1 if phase == "pre" else k
            states[at][(ty, PAIRS[SLOTS[(i, j)]])] = (v, float(rng.uniform(0.8, 1.0)))
        if rng.random() < noise:
            ty, pair = ("dsr", PAIRS[1]) if rng.random() < 0.5 else ("ssr", PAIRS[0])
            states[k][(ty, pair)] = ("stable" if ty == "dsr" else "none", 0.9)
    for k in range(events):
        if rng.random() < 0.05:
            labels[k] = "approach" if labels[k] == "lift" else "lift"
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                        {"id": "table", "category": "table"}],
            "events": [{"k": k, "label": {"primitive": labels[k],
                                          "args": ["hand", "cup", "table"] if labels[k] == "lift" else ["hand", "cup"]},
                        "relations": [{"type": ty, "subject": a, "object": b, "value": v, "confidence": round(c, 3)}
                                      for (ty, (a, b)), (v, c) in states[k].items()]}
                       for k in range(events)]}


@pytest.fixture(scope="session")
def planted(tmp_path_factory) -> tuple[Path, object]:
    folder = tmp_path_factory.mktemp("planted")
    rng = np.random.default_rng(7)
    files = []
    for n in range(12):
        files.append(folder / f"chain{n}.json")
        files[-1].write_text(json.dumps(_planted_chain(rng)))
    out = folder / "learned.lp"
    return out, learn_files(files, "kitchen", out, folder / "learned.md")


def test_the_planted_conditions_are_recovered(planted):
    out, result = planted
    (lift,) = [i for i in result.learned if i.primitive == "lift"]
    weights = {c: w for c, w, _, _ in lift.conditions}
    assert all(weights.get(c, 0) > 0 for c in PLANTED)  # every planted condition argues for lift
    assert max(weights, key=weights.get) in PLANTED
    # on average the planted conditions weigh at least twice as much as the others in lift's favour
    others = [w for c, w in weights.items() if c not in PLANTED and w > 0]
    assert sum(weights[c] for c in PLANTED) / len(PLANTED) >= 2 * sum(others) / max(1, len(others))
    assert lift.slots[0] == "manipulator" and lift.slots[2] == "support"
    assert lift.threshold >= 250  # nothing in lift's favour: not feasible (idle means nothing fits)
    assert not any(d.severity == "error" for d in check_files([*domain_files("kitchen"), out]))
    text = out.read_text()
    assert "learned(lift)." in text and "learned_prior(lift, approach," in text
    assert re.search(r"% ---- lift\(M, O, X\): \d+ examples in \d+ chains", text)


def test_the_learned_file_is_decided_by_the_real_reasoner(planted):
    out, _ = planted
    kb = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    assert "lift" in kb.library.learned and kb.library.signatures["lift"][0] == "manipulator"
    rel = {"contact": "N", "ssr": "none", "dsr": "stable"}
    before = {(ty, p): rel[ty] for ty in rel for p in PAIRS} | {("dsr", PAIRS[0]): "getting_close",
                                                                 ("ssr", PAIRS[1]): "on"}
    after = dict(before) | {("dsr", PAIRS[1]): "moving_apart", ("ssr", PAIRS[0]): "above"}
    doc = {"format": "esec/1", "domain": "kitchen",
           "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                       {"id": "table", "category": "table"}],
           "events": [{"k": k, "relations": [{"type": ty, "subject": a, "object": b, "value": v, "confidence": 0.9}
                                             for (ty, (a, b)), v in state.items()]}
                      for k, state in enumerate((before, after))]}
    decision = Reasoner(kb).decide(parse_chain(doc), Options(horizon=2, explain=True))
    assert instance(decision.current) == "lift(hand, cup, table)"
    assert "lift" in decision.explanation.text


# ---- the scenario table, learned: decided, explained and plain-clingo-equivalent -----------------

@pytest.fixture(scope="module")
def scenario_kb(tmp_path_factory) -> KnowledgeBase:
    """kitchen with a library learned from the scenario table's chains (every variant, event 1
    labelled with the scene's primitive)."""
    folder = tmp_path_factory.mktemp("scenes")
    files = []
    for scene in SCENES:
        for variant in ("clean", "distractors", "noisy"):
            doc = chain(scene, variant)
            name, args = scene.current.split("(")
            doc["events"][1]["label"] = {"primitive": name, "args": args.rstrip(")").split(", ")}
            files.append(folder / f"{scene.name}_{variant}.json")
            files[-1].write_text(json.dumps(doc))
    out = folder / "learned.lp"
    learn_files(files, "kitchen", out)
    return KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])


def test_the_learned_scenario_library_decides_the_scenario_table(scenario_kb, reasoner):
    """No worse than the hand-written library, the `unknown` variant (roles by behaviour) unseen."""
    learned = Reasoner(scenario_kb)

    def hits(r: Reasoner) -> list[bool]:
        return [instance(r.decide_event(parse_chain(chain(s, v)), 1, Options(horizon=1)).current) == s.current
                for s in SCENES for v in VARIANTS]

    assert sum(hits(learned)) >= sum(hits(reasoner)) == len(SCENES) * len(VARIANTS)


@pytest.mark.parametrize("scene", SCENES[:6], ids=lambda s: s.name)
def test_learned_rules_are_proved_and_run_by_plain_clingo(scenario_kb, scene):
    from tests.kb.test_explain import test_proof_trees_are_sound_and_well_founded as proofs
    from tests.kb.test_reasoner import _plain_clingo
    from tests.kb.test_reasoner import test_unrolled_lookahead_answers_as_the_parts_ground_one_by_one as unrolled

    reasoner = Reasoner(scenario_kb)
    proofs(scenario_kb, reasoner, scene, "clean")
    unrolled(scenario_kb, scene, "clean")
    doc = parse_chain(chain(scene, "clean"))
    answer = _plain_clingo([str(p) for p in scenario_kb.files], decision_facts(doc, 1))
    found = re.search(r"current\((\w+),\(([^)]*)\)\)", answer)
    decided = reasoner.decide_event(doc, 1, Options(horizon=1)).current
    table = SymbolTable.of(doc)
    assert found and (found[1], found[2].split(",")) == (decided.primitive, [table.to_asp[a] for a in decided.args])


# ---- bad input: exit 2, nothing written -------------------------------------------------------------

def _labelled() -> dict:
    doc = chain(SCENES[1])
    doc["events"][1]["label"] = {"primitive": "grasp", "args": ["hand", "cup"]}
    return doc


def _with(path: str, value) -> dict:
    doc = copy.deepcopy(_labelled())
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    node[int(last) if last.isdigit() else last] = value
    return doc


BAD = [
    ("unknown label", _with("events.1.label", "juggle"), "events[1].label.primitive", "not a primitive"),
    ("label arg not an object", _with("events.1.label", {"primitive": "grasp", "args": ["hand", "mug"]}),
     "events[1].label.args[1]", "'mug' is not an object id"),
    ("another domain", _with("domain", "assembly"), "domain", "not the 'kitchen'"),
    ("no labelled event", _with("events.1.label", None), "events[].label", "no labelled event"),
    ("not JSON", "{", "", "not JSON"),
    ("not esec/1", _with("format", "esec/9"), "format", "esec/1"),
]


@pytest.mark.parametrize(("doc", "field", "message"), [pytest.param(d, f, m, id=n) for n, d, f, m in BAD])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, doc, field, message):
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps(_labelled()))
    bad.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    out, report = tmp_path / "learned.lp", tmp_path / "learned.md"
    out.write_text("% the previous file\n")
    chains = [str(bad)] if "label" in field and "[]" in field else [str(good), str(bad)]  # none labelled at all
    code = main(["kb", "learn", *chains, "--domain", "kitchen", "-o", str(out), "--report", str(report)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert field in err and message in err and (str(bad) in err or len(chains) == 1), err
    assert out.read_text() == "% the previous file\n" and not report.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "good.json", "learned.lp"]


def test_missing_chain_file_exits_2(tmp_path, capsys):
    code = main(["kb", "learn", str(tmp_path / "none.json"), "--domain", "kitchen", "-o", str(tmp_path / "x.lp")])
    assert code == 2 and "cannot read" in capsys.readouterr().err and not (tmp_path / "x.lp").exists()


def test_infer_adds_rule_files_and_refuses_bad_ones(tmp_path, capsys):
    doc = tmp_path / "chain.json"
    doc.write_text(json.dumps(chain(SCENES[1])))
    extra = tmp_path / "extra.lp"
    extra.write_text("threshold(grasp, 990).\n")  # grasp (confidence 0.92 at most) is no longer feasible
    assert main(["infer", str(doc), "--json", "--no-explain"]) == 0
    assert json.loads(capsys.readouterr().out)["current"]["primitive"] == "grasp"
    assert main(["infer", str(doc), "--json", "--no-explain", "--rules", str(extra)]) == 0
    assert json.loads(capsys.readouterr().out)["current"]["primitive"] != "grasp"
    broken = tmp_path / "broken.lp"
    broken.write_text("threshold(grasp 990).\n")
    assert main(["infer", str(doc), "--rules", str(broken)]) == 2
    assert "broken.lp:1" in capsys.readouterr().err
    assert main(["infer", str(doc), "--rules", str(tmp_path / "none.lp")]) == 2


def test_the_bias_floor_and_l1_are_the_callers(tmp_path):
    """`learn(..., l1=, theta_min=)` (evaluation.labelled's LEARN_L1, LEARN_THETA_MIN for the tabletop
    library): every threshold at or above the floor given, more L1 keeps fewer conditions, and a floor
    at or under 0 is refused (an instance with nothing in its favour must stay infeasible)."""
    from kb.learn.library import learn
    rng = np.random.default_rng(7)
    chains = [parse_chain(_planted_chain(rng)) for _ in range(6)]
    base = domain_files("kitchen")
    low = learn(chains, "kitchen", base, score=False, theta_min=0.1)
    assert all(i.threshold >= 50 for i in low.learned)  # 2T = 1000 theta
    sparse = learn(chains, "kitchen", base, score=False, l1=0.02, theta_min=0.1)
    assert sum(len(i.conditions) for i in sparse.learned) < sum(len(i.conditions) for i in low.learned)
    with pytest.raises(ValueError, match="theta_min must be positive"):
        learn(chains, "kitchen", base, score=False, theta_min=0.0)


def test_class_balance_weighs_rare_labels_up():
    """kb.learn.model.event_weights: balance 0 weighs every counted event 1; balance 1 gives every label
    (idle a label of its own) the same total weight; the weights have mean 1 and an event without a gold
    instance or idle label (not counted) weighs 0."""
    from kb.learn.model import Instances, event_weights
    # events 0-2 labelled A (primitive 0), event 3 labelled B (1), event 4 idle, event 5 not counted
    inst = Instances(("A", "B"), (2, 2), primitive=np.array([0, 0, 0, 1, 0, 1, 1]),
                     event=np.array([0, 1, 2, 3, 4, 5, 0]), row=np.arange(7),
                     gold=np.array([True, True, True, True, False, False, False]),
                     idle=np.array([False, False, False, False, True, False]))
    assert event_weights(inst, 0.0).tolist() == [1, 1, 1, 1, 1, 0]
    w = event_weights(inst, 1.0)
    assert w[5] == 0 and w[:5].mean() == pytest.approx(1.0)
    assert w[:3].sum() == pytest.approx(w[3]) == pytest.approx(w[4])
    assert w[3] > w[0]


@pytest.mark.parametrize("objects, expected", [
    ((("hand", "hand"), ("cup", "cup"), ("plate_1", "plate"), ("table", "table")), "table"),  # a fixture first
    ((("hand", "hand"), ("cup", "cup"), ("Plate 2", "plate"), ("plate_1", "plate")), "plate_1"),  # solver's order
    ((("hand", "hand"), ("cup", "cup")), None),
    # no object of a support category: the first the cup rests on (a support by behaviour)
    ((("hand", "hand"), ("cup", "widget"), ("slab", "slab"), ("ledge", "ledge")), "ledge")])
def test_the_rules_bind_the_context_slot_as_the_examples_do(objects, expected):
    """context/1 (kb/rules/roles.lp) is kb learn's context_of: one object, though the cup rests on every
    other object (each of them fills `support` by behaviour); where none is of a support category, the
    first of those it rests on."""
    ids = [i for i, _ in objects]
    rests = [{"type": ty, "subject": "cup", "object": o, "value": v, "confidence": 0.9}
             for o in ids[2:] for ty, v in (("contact", "T"), ("ssr", "on"))]
    doc = {"format": "esec/1", "domain": "tabletop", "objects": [{"id": i, "category": c} for i, c in objects],
           "events": [{"k": 0, "relations": rests}]}
    chain_ = parse_chain(doc)
    kb = KnowledgeBase.load("tabletop")
    supports = frozenset(c for c, r in kb.library.category_roles.items() if "support" in r)
    assert context_of(chain_, supports, kb.library.fixtures) == expected
    table = SymbolTable.of(chain_)
    answer = solve_event(kb, decision_facts(chain_, 0, table), Options(horizon=1), 0,
                         {category_constant(c) for _, c in objects}, show="#show context/1. #show fills/2.")
    assert [str(a.arguments[0]) for a in answer.of("context")] == ([table.to_asp[expected]] if expected else [])
    fills = {str(a.arguments[0]) for a in answer.of("fills") if str(a.arguments[1]) == "support"}
    assert fills == {table.to_asp[i] for i in ids[2:]}


def test_the_expert_prior_keeps_the_written_conditions_where_the_data_is_silent():
    """kb.learn.model.Prior (induce_all's ``written``, ``prior``): pulled toward the hand-written lift, the
    learned lift keeps every written condition with a positive weight, although the planted chains'
    relations are random on all but the planted ones; without the pull (0) the same data keeps fewer of
    them; a negative strength is refused."""
    from kb.learn.library import learn
    from kb.learn.model import Prior
    rng = np.random.default_rng(7)
    chains = [parse_chain(_planted_chain(rng)) for _ in range(6)]
    base = domain_files("kitchen")
    library = KnowledgeBase.from_files("kitchen", base).library
    written = {(ph, ty, i, j, value_from_asp(v, ty)) for ph in ("pre", "post")
               for ty, i, j, v in getattr(library, ph)["lift"]}

    def kept(strength: float) -> set:
        from kb.learn import model
        before, model.PRIOR = model.PRIOR, strength
        try:
            lift = next(i for i in learn(chains, "kitchen", base, score=False).learned if i.primitive == "lift")
        finally:
            model.PRIOR = before
        return {c for c, w, _, _ in lift.conditions if w > 0} & written

    assert kept(1.0) == written
    assert len(kept(0.0)) < len(written)
    with pytest.raises(ValueError, match="strength must be at least 0"):
        Prior((np.zeros(2),), -1.0)
