"""The exceptions esec-lam raises, one hierarchy for every package.

    EsecError
    +-- ChainError            an event chain (or other input document) is invalid
    |   +-- MediaError        a video that cannot be opened or decoded
    +-- KnowledgeBaseError    rule files cannot be used
    |   +-- UnknownDomain     a request names a domain that is not installed
    |   +-- RuleError         parse errors or refused constructs, with file:line:column
    +-- SolveError            the solver failed on valid input
    |   +-- SolveTimeout      the solve ran past its time limit
    |       +-- GroundTimeout grounding ran past it (the rules ground without bound on this input)
    +-- PerceptionError       a detector backend cannot run (model missing, bad export)

Third-party errors (pydantic, clingo, OpenCV, torch) are translated where they arise, with the
original chained as ``__cause__``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


class EsecError(Exception):
    """Base of every error esec-lam raises on purpose."""


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input: where (a dotted/indexed path) and why."""

    loc: str
    msg: str

    def __str__(self) -> str:
        return f"{self.loc}: {self.msg}" if self.loc else self.msg


class ChainError(EsecError, ValueError):
    """An input document was rejected; ``problems`` names every field and reason."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("; ".join(str(p) for p in problems))

    def __reduce__(self) -> tuple[Any, ...]:  # errors cross process boundaries (the service's workers) intact
        return ChainError, (self.problems,)


class KnowledgeBaseError(EsecError):
    """The knowledge base cannot be loaded or used."""


class UnknownDomain(KnowledgeBaseError, LookupError):
    def __init__(self, domain: str, available: list[str]):
        self.domain = domain
        self.available = available
        super().__init__(f"unknown domain {domain!r}; installed: {', '.join(available) or 'none'}")

    def __reduce__(self) -> tuple[Any, ...]:
        return UnknownDomain, (self.domain, self.available)


@dataclass(frozen=True)
class Diagnostic:
    """A finding of the rule checker, located in a rule file."""

    file: str
    line: int
    column: int
    message: str
    severity: str = "error"  # "error" or "warning"

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: {self.severity}: {self.message}"


class RuleError(KnowledgeBaseError):
    """Rule files failed the check; ``diagnostics`` holds the errors (and warnings)."""

    def __init__(self, diagnostics: list[Diagnostic]):
        self.diagnostics = diagnostics
        errors = [d for d in diagnostics if d.severity == "error"]
        super().__init__("\n".join(str(d) for d in errors or diagnostics))

    def __reduce__(self) -> tuple[Any, ...]:
        return RuleError, (self.diagnostics,)


class SolveError(EsecError):
    """clingo failed on input that passed validation."""


class Unsatisfiable(SolveError):
    """A domain's rules have no answer set for an event of valid input (a constraint that every
    candidate violates, ``:- .``): the rules chosen for the input are at fault, not the server."""

    def __init__(self, domain: str, k: int):
        self.domain = domain
        self.k = k
        super().__init__(f"the rules of domain {domain!r} have no answer for event k={k} (unsatisfiable)")

    def __reduce__(self) -> tuple[Any, ...]:
        return Unsatisfiable, (self.domain, self.k)


class SolveTimeout(SolveError, TimeoutError):
    def __init__(self, seconds: float, k: int):
        self.seconds = seconds
        self.k = k
        super().__init__(f"solving event k={k} exceeded the time limit of {seconds:g} s")

    def __reduce__(self) -> tuple[Any, ...]:
        return SolveTimeout, (self.seconds, self.k)


class GroundTimeout(SolveTimeout):
    """Grounding one event ran past the time limit: the rules ground without bound (or nearly) on
    this input. clingo's grounder cannot be interrupted, so the grounding goes on in a thread of the
    process that raised this until it ends or runs out of memory (kb.reasoner.Options.bounded_grounding)."""

    def __init__(self, seconds: float, k: int):
        super().__init__(seconds, k)
        self.args = (f"grounding event k={k} exceeded the time limit of {seconds:g} s: do the rules ground "
                     f"without bound on this input?",)

    def __reduce__(self) -> tuple[Any, ...]:
        return GroundTimeout, (self.seconds, self.k)


class MediaError(ChainError):
    """A video input was rejected: it cannot be opened or decoded (the reason is named)."""

    def __init__(self, source: str, reason: str):
        self.source, self.reason = source, reason
        super().__init__([Problem(source, reason)])

    def __reduce__(self) -> tuple[Any, ...]:
        return MediaError, (self.source, self.reason)


class PerceptionError(EsecError):
    """A detector backend cannot run on valid input (its model is missing or malformed)."""
