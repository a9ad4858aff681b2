"""The symbolic core of esec-lam: the esec/1 schema, the clingo knowledge base, the reasoner.

    from kb import KnowledgeBase, Options, Reasoner, parse_chain

    reasoner = Reasoner(KnowledgeBase.load("kitchen"))
    decision = reasoner.decide(parse_chain(document), Options(horizon=3))
"""

from kb.errors import (
    ChainError,
    EsecError,
    KnowledgeBaseError,
    MediaError,
    PerceptionError,
    RuleError,
    SolveError,
    SolveTimeout,
    UnknownDomain,
    Unsatisfiable,
)
from kb.knowledge import KnowledgeBase, available_domains
from kb.reasoner import Options, Reasoner
from kb.schema import EventChain, parse_chain

__all__ = [
    "ChainError",
    "EsecError",
    "EventChain",
    "KnowledgeBase",
    "KnowledgeBaseError",
    "MediaError",
    "Options",
    "PerceptionError",
    "Reasoner",
    "RuleError",
    "SolveError",
    "SolveTimeout",
    "UnknownDomain",
    "Unsatisfiable",
    "available_domains",
    "parse_chain",
]
