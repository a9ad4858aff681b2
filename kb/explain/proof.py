"""Proof trees from the rules that fired in the solver's answer.

The explanation is derived mechanically from the program and the optimal answer set,
so a rule a domain expert adds tomorrow is explained without anyone writing text for it.
At load time every statement of the knowledge base is rewritten once (``ProofProgram``),
its pools unfolded first:

* a rule ``H :- B.`` of source location L becomes
  ``__fired(L, H, Vars, List, Positive, Negative) :- __need(H), B.``: Positive is the tuple of
  its positive body atoms (what the proof reads), List the same atoms as a list ``(A, (B, ()))``
  that generic rules (``_generic``) read to spread ``__need`` to them, Negative its negative literals
  (shown as "not ..."), Vars its variables where the body has an aggregate (to tell instances
  apart);
* each element of a body aggregate adds ``__counted(L, H, Vars, List) :- __fired(L, H, Vars, ...),
  Condition.``, List the positive atoms of the element's condition (what the aggregate counted);
* a choice element ``{ H : C }`` fires like ``H :- C, B.``;
* a weak constraint ``:~ B. [W@P, T]`` becomes ``__weak(L, W, P, (T)) :- B.``;
* the look-ahead's parts arrive unrolled (kb.compile): a step's rules are rules of their own.

Explaining an answer grounds that program as part ``explain`` of the decided Control, seeded
with ``__need`` for the atoms to explain, and solves it once more with the decided choices fixed
(kb.explain.supports.collect): body literals, negation and aggregates are evaluated by clingo itself
against the answer, and only rule instances whose body holds are reported, on demand from the
goals down. ``__need`` spreads to the children, so the grounding touches the support of the
goals only. Its cost is mostly gringo's preparation of the rewritten rules, the same for every
decision: one rule per aggregate element, not per counted atom, keeps it down.

kb.explain.supports turns what the grounding reports into bounded, well-founded trees.
"""

from __future__ import annotations

import contextlib
import itertools
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import clingo
from clingo import ast

from kb.asp.syntax import (
    ELEMENTS,
    UNBINDING,
    Signature,
    add,
    heads,
    literal_atom,
    parse,
    positive,
    predicates,
    show,
    signature,
    variables,
)

FIRED, COUNTED, NEED, WEAK = "__fired", "__counted", "__need", "__weak"


def _generic(longest: int) -> str:
    """What a rule instance's body needs, and what its aggregates counted, is explained in turn:
    the i-th atom of each list of __fired and __counted is needed, for i up to the ``longest``
    list. One rule per position rather than a walk down the list one pair at a time: gringo
    grounds the recursive component in rounds, and a walk would take a round per element on
    every level of a proof."""
    rules = [f"__list(L) :- {FIRED}(_, _, _, L, _, _).", f"__list(L) :- {COUNTED}(_, _, _, L)."]
    for i in range(longest):
        rules.append(f"{NEED}(A) :- __list({'(_, ' * i}(A, _){')' * i}).")
    return "\n".join(rules)


@dataclass(frozen=True)
class Source:
    """Where a rule is written: what a proof node cites."""

    file: str
    line: int
    text: str

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


def _display_path(filename: str) -> str:
    """A rule file as a proof names it: ``kb/rules/decide.lp`` for the bundled rules, and a file of a
    knowledge base served from elsewhere (a data directory, ``ESEC_LAM_KB_DIR``) by its place in that
    base's layout (``kb/domains/mine/x.lp``), so an answer never shows where the server keeps its
    files; any other file (``--rules`` of the caller's own) as given."""
    path = Path(filename)
    with contextlib.suppress(ValueError):
        return path.resolve().relative_to(Path(__file__).resolve().parents[2]).as_posix()
    parts = path.parts
    if len(parts) >= 3 and parts[-2] == "rules":
        return Path("kb", *parts[-2:]).as_posix()
    if len(parts) >= 4 and parts[-3] == "domains":
        return Path("kb", *parts[-3:]).as_posix()
    return filename


class _SourceText:
    def __init__(self) -> None:
        self.files: dict[str, list[str]] = {}

    def of(self, location: ast.Location) -> Source:
        begin, end = location.begin, location.end
        if begin.filename not in self.files:
            try:
                self.files[begin.filename] = Path(begin.filename).read_text().splitlines()
            except OSError:
                self.files[begin.filename] = []
        lines = self.files[begin.filename][begin.line - 1: end.line]
        if lines:
            lines[-1] = lines[-1][: end.column - 1]
            lines[0] = lines[0][begin.column - 1:]
        text = " ".join(line.strip() for line in lines)
        return Source(_display_path(begin.filename), begin.line, text)


# ---- the rewriting -----------------------------------------------------------------------


def _fn(name: str, *args: ast.AST) -> ast.AST:
    return ast.Function(_LOC, name, list(args), 0)


def _atom(name: str, *args: ast.AST) -> ast.AST:
    return ast.Literal(_LOC, ast.Sign.NoSign, ast.SymbolicAtom(_fn(name, *args)))


def _tuple(items: Iterable[ast.AST]) -> ast.AST:
    return ast.Function(_LOC, "", list(items), 0)


def _num(n: int) -> ast.AST:
    return ast.SymbolicTerm(_LOC, clingo.Number(n))


_LOC = ast.Location(ast.Position("<proof>", 1, 1), ast.Position("<proof>", 1, 1))


class _Anonymous(ast.Transformer):
    """Anonymous variables of positive literals get names (the literal reaches a head)..."""

    def __init__(self, fresh: Iterator[int]):
        self.fresh = fresh

    def visit_Variable(self, node: ast.AST) -> ast.AST:
        return ast.Variable(node.location, f"Anon{next(self.fresh)}_") if node.name == "_" else node


class _Marker(ast.Transformer):
    """... while in a negative literal they stay anonymous, shown as "_" in its child term."""

    def visit_Variable(self, node: ast.AST) -> ast.AST:
        return ast.SymbolicTerm(node.location, clingo.String("_")) if node.name == "_" else node


def _name_anonymous(literals: Iterable[ast.AST], fresh: Iterator[int]) -> list[ast.AST]:
    return [_Anonymous(fresh).visit(lit) if positive(lit) else lit for lit in literals]


def _var(name: str) -> ast.AST:
    return ast.Variable(_LOC, name)


@dataclass
class ProofProgram:
    """Rules of the knowledge base rewritten to report which of their instances fire (module doc)."""

    statements: list[ast.AST] = field(default_factory=list)
    sources: list[Source] = field(default_factory=list)
    choices: set[Signature] = field(default_factory=set)  # heads of choice rules
    shown: set[Signature] = field(default_factory=set)    # #show signatures
    show_cache: dict[tuple[Signature, ...], list[ast.AST]] = field(default_factory=dict, repr=False)
    #: per statement, the predicates of the decided program it cannot fire without (``_needs``)
    needs: list[frozenset[Signature]] = field(default_factory=list, repr=False)

    @classmethod
    def of(cls, statements: Iterable[ast.AST], roots: Iterable[Signature] | None = None) -> ProofProgram:
        """Rewrite ``statements``; with ``roots``, only rules the proofs of those predicates can reach."""
        # pools unfolded first: gringo would unfold each pool of the rewriting (head, body,
        # children) on its own, into combinations that can never fire
        statements = [variant for stm in statements for variant in
                      (stm.unpool() if stm.ast_type in (ast.ASTType.Rule, ast.ASTType.Minimize) else [stm])]
        reach = _reachable(statements, set(roots)) if roots is not None else None
        defined = Counter(sig for stm in statements if stm.ast_type == ast.ASTType.Rule for sig in heads(stm))
        sole = {sig for sig, n in defined.items() if n == 1}
        out = cls()
        text = _SourceText()
        for stm in statements:
            kind = stm.ast_type
            if kind == ast.ASTType.ShowSignature:
                out.shown.add((stm.name, stm.arity))
            elif kind in (ast.ASTType.Rule, ast.ASTType.Minimize):
                if kind == ast.ASTType.Rule and stm.head.ast_type != ast.ASTType.Literal:
                    out.choices |= heads(stm)
                if reach is not None and kind == ast.ASTType.Rule and not heads(stm) & reach:
                    continue
                rid = len(out.sources)
                out.sources.append(text.of(stm.location))
                out.statements.extend(_rewrite(stm, rid, sole))
        longest = max((_length(lists) for stm in out.statements if (lists := _list_of(stm)) is not None), default=0)
        out.statements[:0] = parse(_generic(longest))
        out.needs = [_needs(stm) for stm in out.statements]
        return out

    def add_to(self, ctl: clingo.Control, goals: Iterable[clingo.Symbol], keep: Iterable[Signature] = ()) -> None:
        """Ground the rewriting as part ``explain`` of ``ctl``, which holds the decided program;
        shown are the rule instances and the atoms of the ``keep`` predicates."""
        facts = [ast.Rule(_LOC, ast.Literal(_LOC, ast.Sign.NoSign, ast.SymbolicAtom(
            ast.SymbolicTerm(_LOC, clingo.Function(NEED, [g])))), []) for g in goals]
        # (a backend here would cost more than these few facts)
        add(ctl, itertools.chain([ast.Program(_LOC, "explain", [])], self.live(ctl), self._shows(tuple(keep)), facts))
        ctl.ground([("explain", [])])

    def live(self, ctl: clingo.Control) -> list[ast.AST]:
        """The statements that can fire in the decided program of ``ctl``: those whose every needed
        predicate has atoms there. The others derive nothing, but gringo would prepare each of them
        (most of what grounding the rewriting costs is that preparation, per statement): a rule of
        the learned primitives, an ablation, or an input this request does not give, for instance."""
        if len(self.needs) != len(self.statements):  # statements added after ``of``
            self.needs = [_needs(stm) for stm in self.statements]
        atoms = ctl.symbolic_atoms
        wanted = set().union(*self.needs)
        present = {sig for sig in wanted if next(iter(atoms.by_signature(*sig)), None) is not None}
        return [stm for stm, needs in zip(self.statements, self.needs, strict=True) if needs <= present]

    def _shows(self, keep: tuple[Signature, ...]) -> list[ast.AST]:
        if keep not in self.show_cache:
            shown = [(FIRED, 6), (COUNTED, 4), (WEAK, 4), *keep]
            self.show_cache[keep] = parse(" ".join(show(name, arity) for name, arity in shown))
        return self.show_cache[keep]

    def chosen(self, ctl: clingo.Control) -> Callable[[clingo.Model], list[clingo.Symbol]] | None:
        """A function of a model: its atoms of choice rules' heads (what fixes an answer); None
        where every choice is shown anyway (then the shown atoms say it, at no cost)."""
        if self.choices <= self.shown:
            return None
        atoms = [a.symbol for sig in self.choices for a in ctl.symbolic_atoms.by_signature(*sig)]
        return lambda model: [a for a in atoms if model.contains(a)]


def _reachable(statements: list[ast.AST], roots: set[Signature]) -> set[Signature]:
    """The predicates a proof of ``roots`` can meet: heads to body atoms, transitively."""
    edges: dict[Signature, set[Signature]] = defaultdict(set)
    for stm in statements:
        if stm.ast_type == ast.ASTType.Rule:
            body = predicates([*stm.body, stm.head])
            for h in heads(stm):
                edges[h] |= body
    seen, todo = set(roots), list(roots)
    while todo:
        for nxt in edges.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


_OWN = frozenset({FIRED, COUNTED, NEED, WEAK, "__list"})


def _needs(stm: ast.AST) -> frozenset[Signature]:
    """The predicates of the decided program a rewritten statement reads in a positive body literal,
    and that of the atom a ``__need`` asks for: no instance fires where one of them has no atom (a
    needed atom is a true atom of the answer, and the part adds no atom of the decided program)."""
    if stm.ast_type != ast.ASTType.Rule:
        return frozenset()
    out = set()
    for lit in stm.body:
        if not positive(lit) or (sig := signature(lit.atom.symbol)) is None:
            continue
        if sig == (NEED, 1):
            term = lit.atom.symbol
            inner = term.arguments[0] if term.ast_type == ast.ASTType.Function else None
            sig = signature(inner) if inner is not None else None
            if sig is None:
                continue
        if sig[0] not in _OWN:
            out.add(sig)
    return frozenset(out)


def _list_of(stm: ast.AST) -> ast.AST | None:
    """The list of atoms a rewritten rule's head carries (__fired, __counted), None for others."""
    atom = literal_atom(stm.head) if stm.ast_type == ast.ASTType.Rule else None
    if atom is None or atom.ast_type != ast.ASTType.Function or atom.name not in (FIRED, COUNTED):
        return None
    lists: ast.AST = atom.arguments[3]
    return lists


def _length(cells: ast.AST) -> int:
    """The length of a list made by ``_cons``."""
    n = 0
    while cells.ast_type == ast.ASTType.Function and cells.arguments:
        n, cells = n + 1, cells.arguments[1]
    return n


def _cons(items: list[ast.AST]) -> ast.AST:
    """A list as nested pairs, (A, (B, ())), so that the generic rules (``_generic``) can read it."""
    out = _tuple([])
    for item in reversed(items):
        out = _tuple([item, out])
    return out


def _rewrite(stm: ast.AST, rid: int, sole: set[Signature]) -> Iterator[ast.AST]:
    rule_id = _num(rid)
    fresh = itertools.count()
    body = _name_anonymous(stm.body, fresh)
    if stm.ast_type == ast.ASTType.Minimize:
        yield ast.Rule(_LOC, _atom(WEAK, rule_id, stm.weight, stm.priority, _tuple(stm.terms)), body)
        return
    head = stm.head
    if head.ast_type == ast.ASTType.Literal:
        atom = literal_atom(head)
        if atom is None or head.sign != ast.Sign.NoSign:
            return  # an integrity constraint or a classically negated head: derives nothing to explain
        heads: list[tuple[ast.AST, list[ast.AST]]] = [(atom, [])]
    elif head.ast_type in (ast.ASTType.Aggregate, ast.ASTType.Disjunction):
        heads = [(a, _name_anonymous(e.condition, fresh)) for e in head.elements
                 if (a := literal_atom(e.literal)) is not None]
    else:
        return  # head aggregates and theory atoms are not explained
    for atom, condition in heads:
        full = condition + body
        aggregates = [lit for lit in full if lit.ast_type == ast.ASTType.Literal
                      and lit.atom.ast_type == ast.ASTType.BodyAggregate]
        # the variables tell instances apart for the aggregates' counted atoms; without
        # aggregates, instances with the same children are the same support
        bound = _tuple(_var(v) for v in variables([atom, *full], ELEMENTS)) if aggregates else _tuple([])
        children = [lit.atom.symbol for lit in full if positive(lit)]
        negative = [_Marker().visit(lit.atom.symbol) for lit in full if lit.ast_type == ast.ASTType.Literal
                    and lit.sign != ast.Sign.NoSign and lit.atom.ast_type == ast.ASTType.SymbolicAtom]
        # A needed atom is true. When this rule alone defines it and its head fixes every variable
        # of the body, the one instance of the rule for that atom is its support, and its body
        # holds: nothing needs joining, the children follow from the head.
        determined = signature(atom) in sole and set(variables(full, ELEMENTS)) <= set(variables(atom, UNBINDING))
        yield ast.Rule(_LOC, _atom(FIRED, rule_id, atom, bound, _cons(children), _tuple(children), _tuple(negative)),
                       [_atom(NEED, atom), *([] if determined else full)])
        fired = _atom(FIRED, rule_id, atom, bound, _var("_"), _var("_"), _var("_"))
        for lit in aggregates:  # the atoms an aggregate of the body counted
            for element in lit.atom.elements:
                condition = _name_anonymous(element.condition, fresh)
                counted = [cond.atom.symbol for cond in condition if positive(cond)]
                if counted:  # one rule per element, its atoms a list (gringo prepares each rule anew)
                    yield ast.Rule(_LOC, _atom(COUNTED, rule_id, atom, bound, _cons(counted)), [fired, *condition])
