"""The scoring of confidences (kb.scoring): the rules' holds/6 (state.lp, credit_scale/3) weigh every observed
relation as the learner's features (kb/learn/examples.py, state_of) do, for every scoring; relative
scoring cancels a scale common to a state; an absent relation still counts nothing."""

from __future__ import annotations

import clingo
import numpy as np
import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.facts import decision_facts
from kb.knowledge import DEFAULT_ROOT
from kb.learn.examples import state_of
from kb.schema import SymbolTable
from kb.scoring import SCORINGS, credit
from kb.vocabulary import RELATION_VALUES, value_from_asp
from tests.kb.scenarios import SCENES, chain

PAIRS = (("hand", "cup"), ("cup", "table"), ("hand", "table"))


def _random_chain(rng: np.random.Generator) -> dict:
    events = []
    for k in range(2):
        rels = [{"type": ty, "subject": a, "object": b, "value": str(rng.choice(vals)),
                 "confidence": round(float(rng.uniform(0.0, 1.0)), 3)}
                for ty, vals in RELATION_VALUES.items() for a, b in PAIRS if rng.random() < 0.8]
        events.append({"k": k, "relations": rels})
    return {"format": "esec/1", "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                                             {"id": "table", "category": "table"}], "events": events}


def _holds(facts: str, scoring: str) -> dict[tuple[int, str, str, str], tuple[str, int]]:
    ctl = clingo.Control(["--warn=none", "-c", f"scoring={scoring}"])
    ctl.load(str(DEFAULT_ROOT / "rules" / "interface.lp"))
    ctl.load(str(DEFAULT_ROOT / "rules" / "state.lp"))
    ctl.add("base", [], facts + "#show holds/6.")
    ctl.ground([("base", [])])
    out = {}
    with ctl.solve(yield_=True) as handle:
        for model in handle:
            for s in model.symbols(shown=True):
                st, ty, a, b, v, w = s.arguments
                out[(st.number, ty.name, a.name, b.name)] = (value_from_asp(v.name, ty.name), w.number)
    return out


@pytest.mark.parametrize("scoring", SCORINGS)
@pytest.mark.parametrize("seed", range(6))
def test_the_rules_score_as_the_learner_reads(scoring, seed):
    doc = parse_chain(_random_chain(np.random.default_rng(seed)))
    table = SymbolTable.of(doc)
    got = _holds(decision_facts(doc, 1, table), scoring)
    want = {(state, ty, table.to_asp[a], table.to_asp[b]): (v, round(w * 1000))
            for state, k in ((-1, 0), (0, 1)) for (ty, a, b), (v, w) in state_of(doc, k, scoring).items()}
    assert got == want


def test_relative_scoring_cancels_a_common_scale():
    assert credit([900, 450, 300], "relative") == credit([600, 300, 200], "relative") == [1000, 500, 333]
    assert credit([900, 450], "paper") == [900, 450]
    assert credit([800, 400], "mean") == [1000, 666]


def test_scaled_confidences_decide_as_clean_ones_under_relative_scoring():
    """A scene whose every confidence is scaled by 0.6 (perception's high noise) is decided as the clean
    one under relative scoring, and goes idle under the paper's."""
    reasoner, hits = Reasoner(KnowledgeBase.load("kitchen")), 0
    for scene in SCENES:
        doc = chain(scene)
        faint = {**doc, "events": [{**e, "relations": [{**r, "confidence": round(r["confidence"] * 0.6, 3)}
                                                       for r in e["relations"]]} for e in doc["events"]]}
        clean = reasoner.decide_event(parse_chain(doc), 1, Options(horizon=1)).current
        relative = reasoner.decide_event(parse_chain(faint), 1, Options(horizon=1)).current
        paper = reasoner.decide_event(parse_chain(faint), 1, Options(horizon=1, scoring="paper")).current
        assert (relative.primitive, relative.args) == (clean.primitive, clean.args), scene
        assert paper.primitive == "idle", scene
        hits += 1
    assert hits == len(SCENES)


def test_unknown_scoring_is_refused():
    with pytest.raises(ValueError, match="scoring must be one of"):
        Options(scoring="linear")


def test_infer_takes_the_scoring(tmp_path, capsys):
    """`infer --scoring paper` decides a faint scene idle where the default (relative) recognises it."""
    import json

    from service.cli import main

    doc = chain(SCENES[0])
    faint = {**doc, "events": [{**e, "relations": [{**r, "confidence": round(r["confidence"] * 0.6, 3)}
                                                   for r in e["relations"]]} for e in doc["events"]]}
    file = tmp_path / "faint.json"
    file.write_text(json.dumps(faint))
    assert main(["infer", str(file), "--json", "--no-explain", "--horizon", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["current"]["primitive"] != "idle"
    assert main(["infer", str(file), "--json", "--no-explain", "--horizon", "1", "--scoring", "paper"]) == 0
    assert json.loads(capsys.readouterr().out)["current"]["primitive"] == "idle"
    with pytest.raises(SystemExit) as refused:
        main(["infer", str(file), "--scoring", "linear"])
    assert refused.value.code == 2 and "invalid choice: 'linear'" in capsys.readouterr().err
