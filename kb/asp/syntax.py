"""The syntax trees of clingo programs: walking them, and what their nodes name.

The rule checker (kb.lint), the partial evaluation (kb.compile) and the rewriting that
explains answers (kb.explain.proof) all read the same trees; what they ask of them is here
once. Rewriting a tree is clingo's own ``ast.Transformer``; reading one is :func:`walk`,
which follows a node's ``child_keys`` in order as the Transformer does.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import clingo
from clingo import ast

Signature = tuple[str, int]  # a predicate: its name and arity

#: nodes under which a variable is not bound by a match (arithmetic, pools, intervals)
UNBINDING = frozenset({ast.ASTType.BinaryOperation, ast.ASTType.UnaryOperation, ast.ASTType.Interval,
                       ast.ASTType.Pool})
#: the elements of aggregates and conditional literals, whose variables are local to them
ELEMENTS = frozenset({ast.ASTType.BodyAggregateElement, ast.ASTType.ConditionalLiteral})


def children(node: ast.AST) -> Iterator[ast.AST]:
    """The direct children of ``node``, in the order of its ``child_keys``."""
    for key in node.child_keys:
        child = getattr(node, key)
        if isinstance(child, ast.AST):
            yield child
        elif child is not None and not isinstance(child, str):  # a sequence of nodes
            yield from (c for c in child if isinstance(c, ast.AST))


def walk(nodes: ast.AST | Iterable[ast.AST], skip: frozenset[ast.ASTType] = frozenset()) -> Iterator[ast.AST]:
    """Every node of the trees ``nodes``, each before its children; nodes of the ``skip`` types
    are left out together with everything under them."""
    stack = [nodes] if isinstance(nodes, ast.AST) else list(nodes)
    stack.reverse()
    while stack:
        node = stack.pop()
        if node.ast_type in skip:
            continue
        yield node
        stack.extend(reversed(list(children(node))))


def signature(term: ast.AST) -> Signature | None:
    """The predicate of an atom's term (``p(X, Y)`` is ``("p", 2)``); None for numbers, strings
    and the like."""
    if term.ast_type == ast.ASTType.Function:
        return term.name, len(term.arguments)
    if term.ast_type == ast.ASTType.SymbolicTerm and term.symbol.type == clingo.SymbolType.Function:
        return term.symbol.name, len(term.symbol.arguments)
    return None


def predicates(nodes: ast.AST | Iterable[ast.AST]) -> set[Signature]:
    """The predicates of the atoms anywhere in ``nodes``."""
    return {s for n in walk(nodes) if n.ast_type == ast.ASTType.SymbolicAtom and (s := signature(n.symbol))}


def literal_atom(lit: ast.AST) -> ast.AST | None:
    """The atom's term of a plain literal (None for comparisons, aggregates and the like)."""
    if lit.ast_type == ast.ASTType.Literal and lit.atom.ast_type == ast.ASTType.SymbolicAtom:
        atom: ast.AST = lit.atom.symbol
        return atom
    return None


def positive(lit: ast.AST) -> bool:
    """Whether ``lit`` is a plain atom without negation (what a match binds)."""
    return (lit.ast_type == ast.ASTType.Literal and lit.sign == ast.Sign.NoSign
            and lit.atom.ast_type == ast.ASTType.SymbolicAtom)


def heads(rule: ast.AST) -> set[Signature]:
    """The predicates a rule derives: its head atom, or the atoms its choice or disjunction
    elements name (not their conditions)."""
    head = rule.head
    literals = [head] if head.ast_type == ast.ASTType.Literal else \
        [e.literal for e in getattr(head, "elements", ()) if hasattr(e, "literal")]
    return {s for lit in literals if (term := literal_atom(lit)) is not None and (s := signature(term))}


def constant(node: ast.AST) -> str | None:
    """The name of a plain constant (``cup``, where a ``#const`` may stand), else None."""
    if node.ast_type == ast.ASTType.SymbolicTerm and node.symbol.type == clingo.SymbolType.Function \
            and not node.symbol.arguments:
        return str(node.symbol.name)
    if node.ast_type == ast.ASTType.Function and not node.arguments and not node.external:
        return str(node.name)
    return None


def constants(term: ast.AST) -> list[tuple[str, ast.AST]]:
    """The plain constants a term may stand for, pools expanded, each with its node."""
    if term.ast_type == ast.ASTType.Pool:
        return [c for arg in term.arguments for c in constants(arg)]
    name = constant(term)
    return [(name, term)] if name is not None else []


def names(nodes: ast.AST | Iterable[ast.AST]) -> set[str]:
    """Every plain constant named anywhere in ``nodes``."""
    return {name for n in walk(nodes) if (name := constant(n)) is not None}


def variables(nodes: ast.AST | Iterable[ast.AST], skip: frozenset[ast.ASTType] = frozenset()) -> list[str]:
    """The named variables of ``nodes`` in the order they first occur (``_`` left out), none
    from under the ``skip`` types (:data:`ELEMENTS`, :data:`UNBINDING`)."""
    found = {n.name: None for n in walk(nodes, skip) if n.ast_type == ast.ASTType.Variable and n.name != "_"}
    return list(found)


def parse(text: str) -> list[ast.AST]:
    """The statements of program text, without the ``#program base.`` clingo puts first."""
    out: list[ast.AST] = []


    def keep(stm: ast.AST) -> None:
        if stm.ast_type != ast.ASTType.Program:
            out.append(stm)

    ast.parse_string(text, keep)
    return out


def parse_files(paths: Iterable[Path]) -> list[ast.AST]:
    """The statements of rule files, in order (``#program`` statements kept: they say the part)."""
    out: list[ast.AST] = []
    ast.parse_files([str(p) for p in paths], out.append)
    return out


def add(ctl: clingo.Control, statements: Iterable[ast.AST]) -> None:
    """Add parsed statements to ``ctl`` (never printed and parsed again)."""
    with ast.ProgramBuilder(ctl) as builder:
        for stm in statements:
            builder.add(stm)


def show(name: str, arity: int, source: str | None = None) -> str:
    """``#show name(X0, ..) : source(X0, ..).``: the atoms of ``source`` (default ``name``) shown as ``name``."""
    xs = ",".join(f"X{j}" for j in range(arity))
    return f"#show {name}({xs}) : {source or name}({xs})."
