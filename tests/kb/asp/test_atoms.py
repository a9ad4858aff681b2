"""The typed reading of answer atoms: every predicate the decoder reads, at the arity the rules show it."""

from __future__ import annotations

import clingo
import pytest

from kb.asp import atoms
from kb.asp.atoms import TABLE, read
from kb.errors import SolveError
from kb.facts import decision_facts
from kb.reasoner import Options, solve_event
from kb.schema import category_constant, parse_chain
from kb.testing.scenes import pick_and_place


def test_an_atom_of_another_arity_fails_loudly_naming_it():
    wrong = clingo.parse_term("candidate(grasp,(hand,cup),1600)")
    with pytest.raises(SolveError, match=r"candidate/3 .* candidate/4"):
        read(atoms.Candidate, {"candidate": [wrong]})


def test_records_read_the_arguments_by_name():
    (c,) = read(atoms.Candidate, [clingo.parse_term("candidate(grasp,(hand,cup),1600,100)")])
    assert (c.primitive.name, str(c.args), c.sigma2, c.cue, c.objective) == ("grasp", "(hand,cup)", 1600, 100, 1800)
    (e,) = read(atoms.Evidence, [clingo.parse_term("evidence(0,post,contact,hand,cup,t,920)")])
    assert (e.step, e.phase, e.relation.type.name, e.relation.value.name) == (0, "post", "contact", "t")
    assert e.permille == 920


def test_the_table_matches_the_answers_of_the_rules(kitchen):
    """Every shown predicate that the table reads comes out of a real decision at the table's arity."""
    chain = parse_chain(pick_and_place(4))
    options = Options(horizon=2, explain=True)
    categories = {category_constant(o.category) for o in chain.objects}
    answer = solve_event(kitchen, decision_facts(chain, 1), options, 1, categories)
    shown = {(s.name, len(s.arguments)) for group in answer.atoms.values() for s in group}
    shown |= {(s.name, len(s.arguments)) for s in answer.supports.model}
    read_here = {"candidate", "current", "choose", "evidence", "gain", "effect", "role", "next_ranked",
                 atoms.NextScore.NAME}
    for name in read_here:
        arity, _ = TABLE[name]
        assert (name, arity) in shown, f"{name}/{arity} is not in the answer: {[n for n in shown if n[0] == name]}"
