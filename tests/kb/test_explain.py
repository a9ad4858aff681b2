"""Explanations: proof trees checked against the rule files and an independent answer set,
the saliency trace, its temporal consistency, verbalisation, idle explanations."""

from __future__ import annotations

import shutil
from dataclasses import replace
from functools import cache
from pathlib import Path

import clingo
import pytest
from clingo import ast

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.explain import supports
from kb.explain.supports import MAX_DEPTH, MAX_NODES, tree_depth, tree_size
from kb.explain.trace import TAU_SAL, Relations, changed_pairs, consistency
from kb.facts import decision_facts
from kb.testing.scenes import pick_and_place
from tests.conftest import REPO, copy_kb
from tests.kb.scenarios import SCENES, VARIANTS, chain

CASES = [pytest.param(s, v, id=f"{s.name}-{v}") for s in SCENES for v in VARIANTS]
EXPLAIN = Options(horizon=1, explain=True)


# ---- an independent answer set: the rule files as written, grounded as lookahead.lp says ----


def full_answer(kb: KnowledgeBase, doc, k: int) -> set[str]:
    ctl = clingo.Control(["--warn=none", "-c", "rollout=greedy"])
    for path in kb.files:
        ctl.load(str(path))
    ctl.add("base", [], decision_facts(doc, k))
    ctl.ground([("base", [])])
    ctl.ground([("carry", [clingo.Number(0)])])
    ctl.ground([("step", [clingo.Number(1), clingo.Number(0)])])
    found: list[set[str]] = []
    ctl.solve(on_model=lambda m: found.append({str(a) for a in m.symbols(atoms=True)}))
    return found[-1]


@cache
def _source(file: str) -> tuple[list[str], list[tuple[int, str, list[str]]]]:
    """A rule file's lines, and where each #program part starts (line, name, parameters)."""
    path = REPO / file
    parts = [(0, "base", [])]
    ast.parse_files([str(path)], lambda s: s.ast_type == ast.ASTType.Program and parts.append(
        (s.location.begin.line, s.name, [p.name for p in s.parameters])))
    return path.read_text().splitlines(), parts


@cache
def _constants(files: tuple[Path, ...]) -> str:
    out: list[str] = []
    ast.parse_files([str(p) for p in files], lambda s: s.ast_type == ast.ASTType.Definition and out.append(str(s)))
    return "\n".join(out)


def nodes(tree, path=()):
    yield tree, path
    for child in tree.get("children", ()):
        yield from nodes(child, (*path, tree["atom"]))


def check_node(node, kb: KnowledgeBase) -> None:
    """The rule is written at file:line, and with the node's children as the only facts
    (negative children absent), clingo derives the node's atom from that rule alone."""
    file, line = node["rule"].rsplit(":", 1)
    lines, parts = _source(file)
    assert node["text"].split()[0] in lines[int(line) - 1], (node["rule"], node["text"])
    if node.get("shared") or node.get("cut"):
        return
    facts = [c["atom"] for c in node.get("children", ()) if not c.get("negative")]
    _, part, params = max(p for p in parts if p[0] <= int(line))
    atom = clingo.parse_term(node["atom"])
    step = atom.arguments[0].number if params else None
    values = [clingo.Number(step), clingo.Number(step - 1)][: len(params)] if params else []
    ctl = clingo.Control(["--warn=none", "-c", "rollout=greedy"])
    ctl.add("base", [], _constants(kb.files) + "\n" + "".join(f"{f}.\n" for f in facts))
    ctl.add(part, params, node["text"])
    ctl.ground([("base", [])] + ([(part, values)] if part != "base" else []))
    assert ctl.symbolic_atoms[atom] is not None, (node["atom"], node["rule"], facts)


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_proof_trees_are_sound_and_well_founded(kitchen, reasoner, scene, variant):
    doc = parse_chain(chain(scene, variant))
    decision = reasoner.decide_event(doc, 1, EXPLAIN)
    answer = full_answer(kitchen, doc, 1)
    relations = {(e, r.type, r.subject, r.object): r for e in (0, 1) for r in doc.events[e].relations}
    for key in ("proof", "proof_next"):
        tree = getattr(decision.explanation, key)
        if tree is None:
            continue
        assert tree_size(tree) <= MAX_NODES + 20 and tree_depth(tree) <= MAX_DEPTH + 2
        for node, path in nodes(tree):
            assert node["atom"] not in path, f"{node['atom']} supports itself"
            if node.get("negative"):
                assert node["atom"].removeprefix("not ") not in answer or "_" in node["atom"]
                continue
            assert node["atom"] in answer, node["atom"]
            if "input" in node:
                given = node["input"]
                if "type" in given:  # a relation: the request's own value and confidence
                    rel = relations[(given["k"], given["type"], given["subject"], given["object"])]
                    assert (given["value"], given["confidence"]) == (rel.value, rel.confidence)
            elif node.get("rule"):
                check_node(node, kitchen)


def test_proof_of_current_reaches_the_transition_facts(reasoner):
    doc = parse_chain(chain(SCENES[1]))  # grasp
    tree = reasoner.decide_event(doc, 1, EXPLAIN).explanation.proof
    assert tree["atom"] == "current(grasp,(hand,cup))" and tree["rule"].startswith("kb/rules/decide.lp:")
    leaves = {(n["input"]["k"], n["input"]["type"], n["input"]["value"], n["input"]["confidence"])
              for n, _ in nodes(tree) if "type" in n.get("input", {})}
    assert {(0, "contact", "N", 0.9), (1, "contact", "T", 0.92), (1, "dsr", "halting_together", 0.8)} <= leaves


def test_proof_names_rule_files_by_their_place_in_the_knowledge_base(tmp_path):
    """A knowledge base served from a data directory is cited as the bundled one is, never by the
    server's own folder."""
    root = copy_kb(tmp_path)
    kb = KnowledgeBase.load("kitchen", root)
    tree = Reasoner(kb).decide_event(parse_chain(chain(SCENES[1])), 1, EXPLAIN).explanation.proof
    rules = {n["rule"].rsplit(":", 1)[0] for n, _ in nodes(tree) if n.get("rule")}
    assert "kb/rules/decide.lp" in rules and not any(str(tmp_path) in r for r in rules), rules


def test_weak_constraints_and_margin(reasoner):
    doc = parse_chain(pick_and_place(4))  # its last event: retreat, with open and release behind
    decision = reasoner.decide_event(doc, 6, Options(horizon=1, explain=True, top_k=5))
    ex = decision.explanation
    weak = {(w.rule.split(":")[0], w.priority) for w in ex.weak_constraints}
    assert ("kb/rules/decide.lp", 12) in weak and ("kb/rules/lookahead.lp", 6) in weak
    assert all(isinstance(w.weight, int) for w in ex.weak_constraints)
    runner = max(a.score for a in decision.alternatives)
    assert ex.margin.current == pytest.approx(decision.current.score - runner, abs=1e-3)
    assert ex.margin.next is not None and ex.margin.next >= 0


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_explaining_does_not_change_the_decision(reasoner, scene, variant):
    doc = parse_chain(chain(scene, variant))
    for options in (Options(horizon=3), Options(horizon=2, rollout="joint")):
        plain = reasoner.decide_event(doc, 1, options)
        explained = reasoner.decide_event(doc, 1, Options(**{**options.__dict__, "explain": True}))
        assert explained.explanation is not None and plain.explanation is None
        assert explained.model_copy(update={"explanation": None}).data() == {**plain.data(), "explanation": None}


# ---- the trace -------------------------------------------------------------------------------


def test_trace_saliency_follows_the_transition(reasoner):
    doc = parse_chain(chain(SCENES[1]))  # grasp: contact N -> T, the hand stays above the table
    ex = reasoner.decide_event(doc, 1, EXPLAIN).explanation
    current = [e for e in ex.trace if e["for"] == "current"]
    contact = [e for e in current if e["type"] == "contact"]
    assert {(e["k"], e["value"]) for e in contact} == {(0, "N"), (1, "T")}
    assert all(e["changed"] and e["saliency"] == e["confidence"] for e in contact)
    assert all(0 <= e["saliency"] <= 1 and e["saliency"] >= TAU_SAL for e in ex.trace)
    assert max(w.saliency for w in ex.events) == max(e["saliency"] for e in ex.trace)
    omega = ex.primitive_saliency
    assert omega[0]["omega"] == 1.0 and all(0 <= o["omega"] <= 1 for o in omega)


def _one_change_at_a_time() -> dict:
    """A hand approaches, touches, holds, moves and lets go of a cup: at most one relation
    changes per event, and the scene rests for an event after each change."""
    rel = lambda ty, a, b, v, p=0.9: {"type": ty, "subject": a, "object": b, "value": v, "confidence": p}  # noqa: E731
    state = {("contact", "hand", "cup"): "N", ("dsr", "hand", "cup"): "stable",
             ("contact", "cup", "table"): "T", ("ssr", "cup", "table"): "on",
             ("dsr", "cup", "table"): "halting_together", ("contact", "hand", "table"): "N"}
    steps = [("dsr", "hand", "cup", "getting_close"), ("contact", "hand", "cup", "T"),
             ("dsr", "hand", "cup", "halting_together"), ("dsr", "hand", "cup", "moving_together"),
             ("dsr", "hand", "cup", "halting_together"), ("contact", "hand", "cup", "N"),
             ("dsr", "hand", "cup", "moving_apart")]
    changes = [None] + [c for step in steps for c in (step, None)]
    events = []
    for k, change in enumerate(changes):
        if change:
            state[change[:3]] = change[3]
        events.append({"k": k, "relations": [rel(*key, v) for key, v in state.items()]})
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                        {"id": "table", "category": "table"}], "events": events}


def test_traces_change_only_where_the_relations_changed(reasoner):
    doc = parse_chain(_one_change_at_a_time())
    decisions = [reasoner.decide_event(doc, k, EXPLAIN) for k in range(len(doc.events))]
    measured = consistency(doc, decisions)
    assert measured["compared"] >= 12
    assert measured["consistency"] >= 0.95, measured
    # the measure can fail: a confidence of an unchanged relation that drifts is caught
    drifting = _one_change_at_a_time()
    drifting["events"][5]["relations"][0]["confidence"] = 0.7  # contact(hand, cup) at k=5 only
    doc = parse_chain(drifting)
    decisions = [reasoner.decide_event(doc, k, EXPLAIN) for k in range(len(doc.events))]
    assert consistency(doc, decisions)["consistency"] < measured["consistency"]


def test_relation_index_answers_as_a_scan_of_the_events():
    """kb.explain.trace.Relations looks relations up by pair; it must say what changed_pairs and a scan say,
    also where an SSR is given in both orders (the later one in the event counts for the pair)."""
    doc = _one_change_at_a_time()
    for event in doc["events"][2:]:  # both orders of one pair; only the later one changes, at k=4
        event["relations"] += [
            {"type": "ssr", "subject": "cup", "object": "hand", "value": "below", "confidence": 0.6},
            {"type": "ssr", "subject": "hand", "object": "cup", "value": "inside" if event["k"] == 4 else "above",
             "confidence": 0.7}]
    chain = parse_chain(doc)
    index = Relations(chain)
    ids = [o.id for o in chain.objects]
    checked = 0
    for k, event in enumerate(chain.events):
        for ty in ("contact", "ssr", "dsr"):
            for a in ids:
                for b in ids:
                    scan = [r for r in event.relations if (r.type, r.subject, r.object) == (ty, a, b)]
                    converse = [r for r in event.relations if (r.type, r.subject, r.object) == (ty, b, a)]
                    assert index.given(k, ty, a, b) == (scan[0] if scan else None)
                    assert index.either(k, ty, a, b) == (scan or converse or [None])[0]
                    assert index.changed(k, ty, a, b) == ((ty, frozenset((a, b))) in changed_pairs(chain, k))
                    checked += index.changed(k, ty, a, b)
    assert checked > 0


# ---- text and idle --------------------------------------------------------------------------


def test_text_names_ids_roles_relations_and_events(reasoner):
    doc = parse_chain(chain(SCENES[1]))
    text = reasoner.decide_event(doc, 1, EXPLAIN).explanation.text
    assert "the manipulator hand grasps cup" in text
    assert "contact(hand, cup) became T at event 1 (0.92)" in text
    assert text.count(".") >= 2 and "Next," in text


def _still(dsr: str, p: float) -> dict:
    return {"format": "esec/1", "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"}],
            "events": [{"k": k, "relations": [
                {"type": "contact", "subject": "hand", "object": "cup", "value": "N", "confidence": 0.9},
                {"type": "dsr", "subject": "hand", "object": "cup", "value": dsr, "confidence": p}]} for k in range(2)]}


@pytest.mark.parametrize(("scoring", "dsr", "p", "sigma", "conditions", "said"), [
    # both of approach's conditions hold, one too uncertainly (the paper's sigma: (0.2 + 0.9) / 2)
    ("paper", "getting_close", 0.2, 0.55, [("dsr", "getting_close", True, 0.2), ("contact", "N", True, 0.9)],
     "dsr(hand, cup) = getting_close at event 1 (0.20) is too uncertain"),
    # relative to the state's most confident relation (0.9 counts 1): (0.1 / 0.9 + 1) / 2
    ("relative", "getting_close", 0.1, 0.5555, [("dsr", "getting_close", True, 0.1), ("contact", "N", True, 0.9)],
     "dsr(hand, cup) = getting_close at event 1 (0.10) is too uncertain"),
    # the hand rests beside the cup: approach lacks its effect
    ("paper", "stable", 0.8, 0.45, [("dsr", "getting_close", False, 0.8), ("contact", "N", True, 0.9)],
     "it lacks dsr(hand, cup) = getting_close at event 1 (observed stable, 0.80)"),
    ("relative", "stable", 0.8, 0.5, [("dsr", "getting_close", False, 0.8), ("contact", "N", True, 0.9)],
     "it lacks dsr(hand, cup) = getting_close at event 1 (observed stable, 0.80)"),
])
def test_idle_explains_the_closest_candidate(reasoner, scoring, dsr, p, sigma, conditions, said):
    decision = reasoner.decide_event(parse_chain(_still(dsr, p)), 1, replace(EXPLAIN, scoring=scoring))
    assert decision.current.primitive == "idle"
    idle = decision.explanation.idle
    assert (idle["primitive"], idle["sigma"], idle["short"]) == ("approach", sigma, round(0.6 - sigma, 4))
    assert [(c["type"], c["value"], c["met"], c["confidence"]) for c in idle["conditions"]] == conditions
    text = decision.explanation.text
    assert "feasibility threshold 0.60" in text and said in text, text
    assert decision.explanation.proof is None


# ---- a rule added tomorrow is explained without code edits ----------------------------------


@pytest.fixture
def overlay(tmp_path):
    root = tmp_path / "kb"
    shutil.copytree(REPO / "kb" / "rules", root / "rules")
    shutil.copytree(REPO / "kb" / "domains" / "kitchen", root / "domains" / "kitchen")
    return root


def test_a_new_rule_file_changes_the_proof(overlay):
    extra = overlay / "domains" / "kitchen" / "zz_expert.lp"
    extra.write_text("% an expert's addition\n"
                     "pre(grasp, ssr, 1, 2, above).\n"
                     "role(O, container) :- category(O, cup).\n"
                     "fills(O, patient) :- role(O, container).\n")
    kb = KnowledgeBase.load("kitchen", overlay)
    doc = chain(SCENES[1])
    for event in doc["events"]:
        event["relations"].append({"type": "ssr", "subject": "hand", "object": "cup", "value": "above",
                                   "confidence": 0.77})
    tree = Reasoner(kb).decide_event(parse_chain(doc), 1, EXPLAIN).explanation.proof
    found = {(n["atom"], n.get("rule", "").rsplit("/", 1)[-1]) for n, _ in nodes(tree)}
    assert ("pre(grasp,ssr,1,2,above)", "zz_expert.lp:2") in found
    assert any(a.startswith("transition(grasp,(hand,cup),pre,ssr,hand,cup,above") for a, _ in found)
    assert any(n.get("input", {}).get("confidence") == 0.77 for n, _ in nodes(tree))


def test_a_primitive_without_template_uses_the_default(overlay):
    (overlay / "domains" / "kitchen" / "zz_tap.lp").write_text(
        "signature(tap, manipulator, patient).\n"
        "pre(tap, contact, 1, 2, n).\npre(tap, dsr, 1, 2, getting_close).\n"
        "post(tap, contact, 1, 2, t).\npost(tap, dsr, 1, 2, moving_apart).\n")
    kb = KnowledgeBase.load("kitchen", overlay)
    doc = {"format": "esec/1", "objects": [{"id": "hand", "category": "hand"}, {"id": "bell", "category": "bell"}],
           "events": [{"k": 0, "relations": [
               {"type": "contact", "subject": "hand", "object": "bell", "value": "N", "confidence": 0.9},
               {"type": "dsr", "subject": "hand", "object": "bell", "value": "getting_close", "confidence": 0.9}]},
               {"k": 1, "relations": [
               {"type": "contact", "subject": "hand", "object": "bell", "value": "T", "confidence": 0.9},
               {"type": "dsr", "subject": "hand", "object": "bell", "value": "moving_apart", "confidence": 0.9}]}]}
    decision = Reasoner(kb).decide_event(parse_chain(doc), 1, EXPLAIN)
    assert decision.current.primitive == "tap"
    assert "manipulator hand performs the primitive on bell (tap)" in decision.explanation.text


def test_symbol_keys_are_equal_exactly_for_equal_symbols():
    """kb.explain.supports keys atoms by clingo's interned handle: a clingo upgrade that broke this breaks proofs."""
    made = clingo.Function("holds", [clingo.Number(0), clingo.Function("contact"), clingo.Tuple_([])])
    parsed = clingo.parse_term("holds(0, contact, ())")
    other = clingo.parse_term("holds(0, contact, (a,))")
    key = supports.key
    assert made == parsed and key(made) == key(parsed) and isinstance(key(made), int)
    assert made != other and key(made) != key(other)


@pytest.mark.parametrize("ablate", [frozenset(), frozenset({"primitives"})])
def test_grounding_only_the_live_statements_explains_the_same(monkeypatch, ablate):
    """ProofProgram.live leaves out the statements that cannot fire in the decided program; the
    explanations are those of the whole rewriting, and some statements are left out."""
    from kb.explain.proof import ProofProgram
    from kb.testing.scenes import scene

    kb = KnowledgeBase.load("kitchen")
    doc = parse_chain(scene("busy", 6))
    options = Options(horizon=3, explain=True, ablate=ablate)
    reasoner = Reasoner(kb, memo_entries=0)
    live = [reasoner.decide_event(doc, k, options) for k in range(len(doc.events))]
    kept: list[tuple[int, int]] = []
    original = ProofProgram.live

    def everything(self, ctl):
        kept.append((len(original(self, ctl)), len(self.statements)))
        return self.statements

    monkeypatch.setattr(ProofProgram, "live", everything)
    whole = [reasoner.decide_event(doc, k, options) for k in range(len(doc.events))]
    assert live == whole
    assert all(explained.explanation is not None for explained in live)
    assert any(n < total for n, total in kept)


def test_needs_of_a_rewritten_rule_name_its_head_and_positive_body():
    from kb.asp.syntax import parse
    from kb.explain.proof import ProofProgram

    program = ProofProgram.of(parse("p(X) :- q(X, Y), not r(Y). t :- p(_)."))
    needs = dict(zip(map(str, program.statements), program.needs, strict=True))
    fired = [n for text, n in needs.items() if text.startswith("__fired(0,")]
    assert fired == [frozenset({("p", 1), ("q", 2)})]
    assert all(n == frozenset() for text, n in needs.items() if text.startswith("__need") or text.startswith("__list"))
