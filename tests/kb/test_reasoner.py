"""The decision on the scenario table: expected current and next, the numpy reference, plain clingo."""

from __future__ import annotations

import re
import subprocess
import sys

import clingo
import pytest

from kb import KnowledgeBase, Options, Reasoner, SolveTimeout, parse_chain
from kb.decision import Effect
from kb.facts import decision_facts
from kb.reasoner import solve_event
from kb.schema import SymbolTable, category_constant
from kb.testing.reference import ReferenceDecision, greedy
from kb.testing.scenes import pick_and_place
from tests.conftest import REPO
from tests.kb.scenarios import SCENES, VARIANTS, chain, instance

CASES = [pytest.param(s, v, id=f"{s.name}-{v}") for s in SCENES for v in VARIANTS]


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_current_is_the_primitive_of_the_transition(reasoner, scene, variant):
    decision = reasoner.decide(parse_chain(chain(scene, variant)), Options(horizon=3))
    assert instance(decision.current) == scene.current
    assert decision.current.k == 1
    assert decision.current.score >= 0.6 * (0.8 if variant == "noisy" else 1.0) * 0.9
    assert decision.rollout[0].primitive == decision.next.primitive
    assert [s.step for s in decision.rollout] == [1, 2, 3]


@pytest.mark.parametrize("scene", [s for s in SCENES if s.next], ids=lambda s: s.name)
def test_next_follows_the_transition(reasoner, scene):
    decision = reasoner.decide(parse_chain(chain(scene)), Options(horizon=1))
    assert instance(decision.next) == scene.next


ROLLOUTS = {  # the greedy rollout at event 1 (H = 3), clean variant
    "approach": ["grasp(hand, cup)", "lift(hand, cup, table)", "place(hand, cup, table)"],
    "grasp": ["lift(hand, cup, table)", "place(hand, cup, table)", "release(hand, cup)"],
    "place": ["release(hand, cup)", "approach(hand, cup)", "grasp(hand, cup)"],
    "release": ["approach(hand, cup)", "grasp(hand, cup)", "lift(hand, cup, table)"],
    "tilt": ["pour(hand, bottle, cup)"],
    "insert": ["remove(hand, carrot, pot)"],
}


@pytest.mark.parametrize("scene", [s for s in SCENES if s.name in ROLLOUTS], ids=lambda s: s.name)
def test_rollout_continues_the_manipulation(reasoner, scene):
    decision = reasoner.decide(parse_chain(chain(scene)), Options(horizon=3))
    expected = ROLLOUTS[scene.name]
    assert [instance(s) for s in decision.rollout][: len(expected)] == expected
    # each step's effects are its primitive's post-conditions, in the caller's ids
    lift = next((s for s in decision.rollout if s.primitive == "lift"), None)
    if lift:
        assert Effect(type="contact", subject="cup", object="table", value="N") in lift.effects


def test_first_event_is_matched_by_its_whole_pattern(reasoner):
    """At k=0 there is no previous state: a hand getting close to a cup is approaching it."""
    document = chain(SCENES[1])  # grasp: event 0 has the hand getting close
    decision = reasoner.decide(parse_chain(document), Options(horizon=1))
    assert instance(decision.per_event[0].current) == "approach(hand, cup)"
    assert [s.primitive for s in decision.segments] == ["approach", "grasp"]


def test_static_scene_is_idle(reasoner):
    document = chain(SCENES[0])
    document["events"] = [document["events"][0], {**document["events"][0], "k": 1}]
    decision = reasoner.decide(parse_chain(document), Options(horizon=0))
    assert decision.current.primitive == "idle" and decision.current.args == []
    assert decision.rollout == []


def test_pick_and_place_segments(reasoner):
    decision = reasoner.decide(parse_chain(pick_and_place(6)), Options(horizon=2))
    assert [s.primitive for s in decision.segments] == [
        "approach", "grasp", "lift", "move", "place", "release", "retreat"]
    assert decision.segments[2].args == ["hand", "cup", "table"]


def test_caller_ids_survive_the_solver(reasoner):
    rename = {"hand": "Right Hand #1", "cup": "cup:blue", "table": "9-table"}
    document = chain(SCENES[1])
    for obj in document["objects"]:
        obj["id"] = rename[obj["id"]]
    for event in document["events"]:
        for rel in event["relations"]:
            rel["subject"], rel["object"] = rename[rel["subject"]], rename[rel["object"]]
    decision = reasoner.decide(parse_chain(document), Options(horizon=1))
    assert decision.current.args == ["Right Hand #1", "cup:blue"]
    assert decision.next.args == ["Right Hand #1", "cup:blue", "9-table"]
    assert decision.roles["Right Hand #1"] == ["manipulator"]


def test_alternatives_are_ranked_and_exclude_the_choice(reasoner):
    decision = reasoner.decide(parse_chain(chain(SCENES[7])), Options(top_k=5))  # push
    scores = [a.score for a in decision.alternatives]
    assert scores == sorted(scores, reverse=True) and scores
    assert all(a.score <= decision.current.score for a in decision.alternatives)
    assert (decision.current.primitive, decision.current.args) not in [
        (a.primitive, a.args) for a in decision.alternatives]


def test_next_alternatives_are_the_look_ahead_ranking_of_step_one(reasoner):
    """next first, then its runners-up best first (score, then specificity), never next itself; the
    joint rollout ranks plans and leaves the field out."""
    doc = parse_chain(pick_and_place(4))
    decision = reasoner.decide_event(doc, 1, Options(top_k=5))
    runners = decision.next_alternatives
    assert runners and len(runners) <= 5
    scores = [a.score for a in runners]
    assert scores == sorted(scores, reverse=True) and scores[0] <= decision.next.score
    assert (decision.next.primitive, decision.next.args) not in [(a.primitive, a.args) for a in runners]
    assert "next_alternatives" not in reasoner.decide_event(doc, 1, Options(rollout="joint")).data()


def test_joint_falls_back_to_greedy_when_too_large(reasoner):
    doc = parse_chain(pick_and_place(12))
    assert reasoner.decide_event(doc, 2, Options(rollout="joint")).rollout_mode == "greedy"
    assert reasoner.decide_event(doc, 2, Options(rollout="joint", joint_limit=12)).rollout_mode == "joint"


def test_solve_time_limit_raises_our_timeout(kitchen):
    # no memo: a solve that happens to finish within the microsecond (clingo solves in its own
    # thread) would otherwise answer every later try from the memo, and none could time out
    reasoner = Reasoner(kitchen, memo_entries=0)
    with pytest.raises(SolveTimeout, match="k=3 exceeded the time limit"):
        for _ in range(20):
            reasoner.decide_event(parse_chain(pick_and_place(40)), 3, Options(horizon=3, time_limit=1e-6))


@pytest.mark.parametrize("field", ["horizon", "top_k", "time_limit"])
def test_options_are_validated(field):
    with pytest.raises(ValueError, match=field):
        Options(**{field: -1})


def test_joint_rollout_plans_no_worse_than_greedy(reasoner):
    doc = parse_chain(chain(SCENES[1]))
    total = {mode: sum(s.score for s in reasoner.decide(doc, Options(horizon=3, rollout=mode)).rollout)
             for mode in ("greedy", "joint")}
    assert total["joint"] >= total["greedy"] - 1e-6


# ---- the numpy reference ------------------------------------------------------------------


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_numpy_reference_agrees(kitchen, reasoner, scene, variant):
    """Same current, next and greedy rollout, with the same integer scores (ties: any of the tied)."""
    doc = parse_chain(chain(scene, variant))
    decision = reasoner.decide_event(doc, 1, Options(horizon=3))
    table = SymbolTable.of(doc)
    ref = ReferenceDecision(kitchen.library, doc, {table.to_asp[o]: set(r) for o, r in decision.roles.items()})

    def asp(d):
        return d.primitive, tuple(table.to_asp[a] for a in d.args)

    answer = solve_event(kitchen, decision_facts(doc, 1), Options(horizon=3), 1,
                         {category_constant(o.category) for o in doc.objects}, show="#show instance/2.")
    lookahead = {(i.arguments[0].name, tuple(str(a) for a in i.arguments[1].arguments))
                 for i in answer.of("instance")}
    # the reference follows the reasoner's pick among exact ties; compare step by step
    current, plan = greedy(ref, 1, 3, [asp(step) for step in decision.rollout], lookahead)
    unit = int(kitchen.library.constants["sigma_unit"]) * 1000
    if current:
        assert asp(decision.current) in [(c.primitive, c.args) for c in current]
        assert decision.current.score == pytest.approx(current[0].units / 2 / unit, abs=1e-4)
    else:
        assert decision.current.primitive == "idle"
    for step, opts in zip(decision.rollout, plan, strict=True):
        if opts:
            assert asp(step) in [(c.primitive, c.args) for c in opts], step
            assert step.score == pytest.approx(opts[0].units / unit, abs=1e-4)
        else:
            assert step.primitive == "idle"


# ---- plain clingo gives the same current -----------------------------------------------------


def _plain_clingo(files: list[str], facts: str) -> str:
    out = subprocess.run([sys.executable, "-m", "clingo", *files, "-", "--outf=0", "-V0"],
                         input=facts, capture_output=True, text=True, cwd=REPO, timeout=60)
    lines = out.stdout.splitlines()
    assert "OPTIMUM FOUND" in lines, out.stdout + out.stderr
    models = [line for line in lines[: lines.index("OPTIMUM FOUND")] if not line.startswith("Optimization")]
    return models[-1]  # the last model before the verdict is the optimal one


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_plain_clingo_yields_the_same_current(kitchen, reasoner, scene, variant):
    doc = parse_chain(chain(scene, variant))
    answer = _plain_clingo([str(p.relative_to(REPO)) for p in kitchen.files], decision_facts(doc, 1))
    found = re.search(r"current\((\w+),\(([^)]*)\)\)", answer)
    decision = reasoner.decide_event(doc, 1, Options(horizon=1))
    table = SymbolTable.of(doc)
    assert found, answer
    assert (found[1], found[2].split(",")) == (decision.current.primitive,
                                               [table.to_asp[a] for a in decision.current.args])


def _part_by_part(kb: KnowledgeBase, facts: str, horizon: int) -> set[str]:
    """The shown atoms of the rule files as written, the look-ahead's parts ground one call each."""
    ctl = clingo.Control(["--warn=none", "-c", "rollout=greedy"])
    for path in kb.files:
        ctl.load(str(path))
    ctl.add("base", [], facts)
    ctl.ground([("base", [])])
    for i in range(1, horizon + 1):
        ctl.ground([("carry", [clingo.Number(i - 1)])])
        ctl.ground([("step", [clingo.Number(i), clingo.Number(i - 1)])])
    found: list[set[str]] = []
    ctl.solve(on_model=lambda m: found.append({str(a) for a in m.symbols(shown=True)}))
    return found[-1]


@pytest.mark.parametrize(("scene", "variant"), CASES)
def test_unrolled_lookahead_answers_as_the_parts_ground_one_by_one(kitchen, scene, variant):
    """kb.compile unrolls step(i, h) and carry(i) into one program: same shown answer, atom for atom."""
    doc = parse_chain(chain(scene, variant))
    categories = {category_constant(o.category) for o in doc.objects}
    for k in (0, 1):
        facts = decision_facts(doc, k)
        answer = solve_event(kitchen, facts, Options(horizon=3), k, categories)
        assert {str(a) for atoms in answer.atoms.values() for a in atoms} == _part_by_part(kitchen, facts, 3)


def test_per_event_next_does_not_depend_on_the_horizon(reasoner):
    doc = parse_chain(pick_and_place(6))
    deep, shallow = (reasoner.decide(doc, Options(horizon=h)).per_event for h in (4, 1))
    assert deep == shallow


def test_per_event_cost_does_not_grow_with_the_chain(kitchen):
    """Each event is decided on its own two states: event 60 grounds what event 4 does."""
    reasoner = Reasoner(kitchen)
    doc = parse_chain(pick_and_place(5, events=63))
    early, late = (reasoner.decide_event(doc, k, Options(horizon=1)) for k in (4, 60))
    assert instance(early.current) == instance(late.current)  # the phases repeat every 7 events
    assert early.current.score == late.current.score


# ---- ablation switches (evaluation, experiment 4) -------------------------------------------


def test_ablations_are_switches_of_the_one_reasoner(kitchen):
    reasoner = Reasoner(kitchen)
    chain = parse_chain(pick_and_place(5))
    full = [s.primitive for s in reasoner.decide(chain, Options(horizon=1)).segments]
    assert full == ["approach", "grasp", "lift", "move", "place", "release", "retreat"]
    # pre-conditions unused: a change is read as the primitive whose post-conditions it matches
    direct = reasoner.decide(chain, Options(horizon=1, ablate={"primitives"}))
    assert [s.primitive for s in direct.segments] != full
    # all relations at confidence 1: the pick-and-place scene is clean, the decisions stay
    flat = reasoner.decide(chain, Options(horizon=1, ablate={"confidence"}))
    assert [s.primitive for s in flat.segments] == full
    assert flat.current.score >= reasoner.decide(chain, Options(horizon=1)).current.score
    with pytest.raises(ValueError, match="unknown ablation memory"):
        Options(ablate={"memory"})
    with pytest.raises(ValueError, match="a set of names"):
        Options(ablate="roles")


BOUNDED = """
import os, pickle, sys, time
from pathlib import Path
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.errors import GroundTimeout
from kb.testing.scenes import pick_and_place
chain = pick_and_place(3)
for event in chain["events"]:
    event["relations"][0]["confidence"] = 0.3
kb = KnowledgeBase.load("runaway", Path(sys.argv[1]))
kb.compiled  # compiled before the clock starts
reasoner = Reasoner(kb)
start = time.monotonic()
try:
    reasoner.decide(parse_chain(chain), Options(horizon=1, time_limit=1.5, bounded_grounding=True))
except GroundTimeout as exc:
    again = pickle.loads(pickle.dumps(exc))
    print(type(again).__name__, round(time.monotonic() - start, 2), again, flush=True)
os._exit(0)  # the abandoned grounding runs on in a thread of this process
"""


def test_bounded_grounding_gives_up_on_rules_that_ground_without_bound(tmp_path):
    from tests.conftest import copy_kb
    root = copy_kb(tmp_path)
    (root / "domains" / "runaway").mkdir()
    (root / "domains" / "runaway" / "runaway.lp").write_text(
        "big(N) :- rel(_, _, _, _, _, P), P < 500, N = 1..200000000.\n")
    out = subprocess.run([sys.executable, "-c", BOUNDED, str(root)], capture_output=True, text=True, timeout=120,
                         cwd=REPO).stdout.split(maxsplit=2)
    assert out[0] == "GroundTimeout" and "grounding event k=" in out[2], out
    assert 1.5 <= float(out[1]) < 1.5 + 1, out
