"""The primitives of the library, read from its rule files: nothing in Python lists them.

A primitive is one block of a rule file (its ``signature``, ``pre``/``post``, ``cue`` and
``template`` facts, see kb/rules/primitives.lp); the core primitives are those of
``kb/rules/``, a domain's are those and its own folder's. Their names are read with clingo's
parser from the ``signature`` facts (what candidates.lp makes ``primitive/1``), in the order in which
the files declare the signatures (core first, then the domain's), an order the generated
priors and the evaluation keep; tests/kb check that the solver's library has the same ones.

    CORE_PRIMITIVES                 ("approach", "grasp", ..., "stir")
    DOMAIN_PRIMITIVES["assembly"]   CORE_PRIMITIVES + ("position", "screw", "unscrew")
    domain_primitives("wiping", root=tmp)   a library that is not the shipped one
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from clingo import ast

from kb.asp import syntax
from kb.errors import Diagnostic, RuleError
from kb.knowledge import DEFAULT_ROOT, available_domains, domain_files

SIGNATURES = {("signature", 3), ("signature", 4)}  # what declares a primitive


def primitives(paths: Iterable[Path]) -> tuple[str, ...]:
    """The primitives that the rule files ``paths`` declare (their ``signature/3,4`` facts, which
    candidates.lp makes ``primitive/1``), each once, in the order the files state them."""
    names: list[str] = []
    for path in paths:  # one file at a time: clingo parses several files in an order of its own
        try:
            statements = syntax.parse_files([path])
        except RuntimeError as exc:
            raise RuleError([Diagnostic(str(path), 0, 0, f"the file does not parse: {exc}")]) from exc
        for stm in statements:
            if stm.ast_type == ast.ASTType.Rule and not stm.body \
                    and (term := syntax.literal_atom(stm.head)) is not None \
                    and syntax.signature(term) in SIGNATURES and term.ast_type == ast.ASTType.Function:
                names += [name for name, _ in syntax.constants(term.arguments[0])]
    return tuple(dict.fromkeys(names))


def core_primitives(root: Path = DEFAULT_ROOT) -> tuple[str, ...]:
    """The primitives of ``root/rules/``: those every domain has."""
    return primitives(sorted((root / "rules").glob("*.lp")))


def domain_primitives(domain: str, root: Path = DEFAULT_ROOT) -> tuple[str, ...]:
    """The primitives of ``domain``: the core ones and its folder's; raises :class:`UnknownDomain`."""
    return primitives(domain_files(domain, root))


def __getattr__(name: str) -> object:
    """``CORE_PRIMITIVES`` and ``DOMAIN_PRIMITIVES`` of the shipped library, read on first use."""
    if name == "CORE_PRIMITIVES":
        value: object = core_primitives()
    elif name == "DOMAIN_PRIMITIVES":
        value = {d: domain_primitives(d) for d in available_domains()}
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


CORE_PRIMITIVES: tuple[str, ...]
DOMAIN_PRIMITIVES: dict[str, tuple[str, ...]]
