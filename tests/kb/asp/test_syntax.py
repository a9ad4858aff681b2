"""The syntax-tree toolkit on parsed rules: what each reading of a tree finds."""

from __future__ import annotations

import clingo
import pytest
from clingo import ast

from kb.asp.syntax import (
    ELEMENTS,
    UNBINDING,
    add,
    constants,
    heads,
    names,
    parse,
    predicates,
    show,
    signature,
    variables,
    walk,
)


def rule(text: str) -> ast.AST:
    (stm,) = parse(text)
    return stm


def test_parse_drops_the_base_program_statement():
    assert [s.ast_type for s in parse("a. b :- a.")] == [ast.ASTType.Rule, ast.ASTType.Rule]


def test_walk_is_preorder_and_skips_whole_subtrees():
    stm = rule("h(X) :- #count{ Y : q(X, Y) } > 1, p(X).")
    kinds = [n.ast_type for n in walk(stm)]
    assert kinds[0] == ast.ASTType.Rule and kinds.index(ast.ASTType.BodyAggregate) < kinds.index(
        ast.ASTType.BodyAggregateElement)
    assert ast.ASTType.BodyAggregateElement not in [n.ast_type for n in walk(stm, ELEMENTS)]


@pytest.mark.parametrize(("text", "expected"), [
    ("h(X) :- p(X, Y), not q(Y).", {("h", 1), ("p", 2), ("q", 1)}),
    ("{ c(X) : d(X) } 1 :- e.", {("c", 1), ("d", 1), ("e", 0)}),
    (":- a(1), b > 2.", {("a", 1)}),
])
def test_predicates(text, expected):
    assert predicates(rule(text)) == expected


@pytest.mark.parametrize(("text", "expected"), [
    ("h(X) :- p(X).", {("h", 1)}),
    ("{ c(X) : d(X); e } 1 :- f.", {("c", 1), ("e", 0)}),  # the elements, not their conditions
    ("a(1); b(2) :- f.", {("a", 1), ("b", 1)}),
    (":- f.", set()),
])
def test_heads(text, expected):
    assert heads(rule(text)) == expected


def test_signature_of_function_and_symbolic_terms():
    term = rule("p(a, 1).").head.atom.symbol
    assert signature(term) == ("p", 2)
    assert signature(ast.SymbolicTerm(term.location, clingo.Function("q", [clingo.Number(1)]))) == ("q", 1)
    assert signature(term.arguments[1]) is None  # a number


def test_constants_expand_pools_and_names_cover_a_statement():
    head = rule("rel(0, dsr, a, b, (stable; nearing), W) :- c.").head.atom.symbol
    assert [name for name, _ in constants(head.arguments[4])] == ["stable", "nearing"]
    assert constants(head.arguments[5]) == []  # a variable
    # atoms of arity 0 are plain constants too (a #const may stand there): compile reads them so
    assert names(rule("x(rollout) :- mode(greedy), e, Y = 3.")) == {"rollout", "greedy", "e"}


def test_variables_in_order_without_the_anonymous_one():
    stm = rule("h(X, Z) :- p(Y, X, _), #sum{ W : q(W) } = Z, Z = V + 1.")
    assert variables(stm) == ["X", "Z", "Y", "W", "V"]
    assert variables(stm, ELEMENTS) == ["X", "Z", "Y", "V"]
    assert variables(rule("h(X + Y, Z) :- p(X, Y, Z).").head, UNBINDING) == ["Z"]


def test_added_statements_ground_with_the_shown_atoms():
    ctl = clingo.Control(["--warn=none"])
    add(ctl, parse("p(1). p(2). q(X) :- p(X). #show. " + show("r", 1, "q")))
    ctl.ground([("base", [])])
    with ctl.solve(yield_=True) as handle:
        model = next(iter(handle))
        assert sorted(str(s) for s in model.symbols(shown=True)) == ["r(1)", "r(2)"]
