"""The reasoner: an event chain in, a decision out (CONTRACT section 3).

Each event is decided by a fresh ``clingo.Control`` that sees only the states of
events k-1 and k, so the cost of an event does not grow with the chain (a single
long-lived Control accumulating events slows down and grows without bound). Within
one decision the look-ahead (parts ``step(i, h)`` and ``carry(i)`` of lookahead.lp,
unrolled by kb.compile) is grounded with the base program in one call and solved once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any, Literal

import clingo

from kb.compile import MAX_STEPS, step_name
from kb.errors import SolveError, SolveTimeout
from kb.explain.explainer import explain
from kb.explain.proof import ProofProgram
from kb.explain.supports import Supports
from kb.facts import decision_facts
from kb.knowledge import KnowledgeBase
from kb.schema import EventChain, SymbolTable, category_constant
from kb.vocabulary import IDLE, value_from_asp

RolloutMode = Literal["greedy", "joint"]
Atoms = list[clingo.Symbol]
#: the switches of the paper's ablation (evaluation, experiment 4): what each turns off
ABLATIONS: dict[str, str] = {
    "confidence": "every observed relation and object counts with confidence 1",
    "affordance": "no affordance cue term (alpha = 0)",
    "roles": "every object fills every argument slot (roles=off)",
    "primitives": "current is scored on the post-conditions that hold at k alone, pre-conditions "
                  "unused (reasoning=off): a direct state -> action mapping",
}
_SWITCHES = {"affordance": "alpha=0", "roles": "roles=off", "primitives": "reasoning=off"}


@dataclass(frozen=True)
class Options:
    horizon: int = 3
    rollout: RolloutMode = "greedy"
    top_k: int = 3
    time_limit: float = 10.0  # seconds per event
    per_event: bool = True
    #: joint look-ahead only for scenes of at most this many objects, greedy above (its
    #: grounding holds every state each plan could reach)
    joint_limit: int = 8
    #: add the explanation (proof trees, trace, text) of the decided event; never changes it
    explain: bool = False
    #: parts of the model switched off (keys of ABLATIONS); for the evaluation's ablation
    ablate: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if isinstance(self.ablate, str):
            raise ValueError(f"ablate takes a set of names, got the string {self.ablate!r}")
        object.__setattr__(self, "ablate", frozenset(self.ablate))
        if unknown := sorted(self.ablate - ABLATIONS.keys()):
            raise ValueError(f"unknown ablation {', '.join(unknown)}; known: {', '.join(ABLATIONS)}")
        if not 0 <= self.horizon <= MAX_STEPS:
            raise ValueError(f"horizon must be in 0..{MAX_STEPS}, got {self.horizon}")
        if self.rollout not in ("greedy", "joint"):
            raise ValueError(f"rollout must be 'greedy' or 'joint', got {self.rollout!r}")
        if not 0 <= self.top_k <= 50:
            raise ValueError(f"top_k must be in 0..50, got {self.top_k}")
        if self.time_limit <= 0:
            raise ValueError(f"time_limit must be positive, got {self.time_limit}")

    @property
    def steps(self) -> int:
        """The look-ahead steps a decision grounds: at least one, since `next` is step 1."""
        return max(1, self.horizon)


@dataclass(frozen=True)
class Answer:
    """The shown atoms of the optimal answer set of one decision, grouped by name."""

    atoms: dict[str, list[clingo.Symbol]]
    solve_ms: float
    rollout: RolloutMode
    supports: Supports | None = None  # the rules that fired, where an explanation was asked for
    explain_ms: float = 0.0

    def of(self, name: str) -> list[clingo.Symbol]:
        return self.atoms.get(name, [])


def _best_model(ctl: clingo.Control, options: Options, k: int,
                chosen: Callable[[clingo.Model], list[clingo.Symbol]] | None = None,
                ) -> tuple[list[clingo.Symbol], list[clingo.Symbol]]:
    """The shown atoms of the optimal answer, and the atoms ``chosen`` picks of it."""
    best: list[tuple[list[clingo.Symbol], list[clingo.Symbol]]] = []

    def keep(model: clingo.Model) -> None:  # only the last (optimal) model is kept
        best[:] = [(model.symbols(shown=True), chosen(model) if chosen else [])]

    with ctl.solve(on_model=keep, async_=True) as handle:
        if not handle.wait(options.time_limit):
            handle.cancel()
            raise SolveTimeout(options.time_limit, k)
        result = handle.get()
    if not result.satisfiable or not best:
        raise SolveError(f"the knowledge base has no answer for event k={k} (unsatisfiable)")
    return best[-1]


def decided_control(kb: KnowledgeBase, facts: str, options: Options, k: int = 0,
                    categories: Iterable[str] | None = None, mode: RolloutMode = "greedy",
                    program: ProofProgram | None = None) -> tuple[clingo.Control, Atoms, Atoms]:
    """One decision in a fresh Control: the Control, ground and solved, the shown atoms of its
    optimal answer, and where ``program`` (the rewriting that explains it) is given, the true
    atoms of its choice rules (what fixes the answer).

    The base program and the look-ahead's steps, unrolled (kb.compile), are one ground call:
    in greedy mode each step's state follows from the steps before it, in joint mode every
    step chooses; one solve ranks current and next.
    """
    constants = [f"rollout={mode}", *(_SWITCHES[a] for a in sorted(options.ablate) if a in _SWITCHES)]
    ctl = clingo.Control(["--warn=none", *(arg for c in constants for arg in ("-c", c))])
    kb.compiled.load_into(ctl, categories if categories is not None else kb.compiled.by_category, options.steps)
    ctl.add("base", [], facts)
    ctl.ground([("base", [])])
    pick = program.chosen(ctl) if program is not None else None
    symbols, chosen = _best_model(ctl, options, k, pick)
    if program is not None and pick is None:  # every choice is shown: the shown atoms fix the answer
        chosen = [s for s in symbols if (s.name, len(s.arguments)) in program.choices]
    return ctl, symbols, chosen


def solve_event(kb: KnowledgeBase, facts: str, options: Options, k: int = 0,
                categories: Iterable[str] | None = None, show: str = "", rollout: RolloutMode | None = None) -> Answer:
    """Decide one event (``decided_control``), explained where the options ask; clingo's failures
    translated into ours."""
    start = time.perf_counter()
    mode = rollout or options.rollout
    try:
        program = kb.proofs.program(options.steps) if options.explain else None
        ctl, symbols, chosen = decided_control(kb, facts + show, options, k, categories, mode, program)
        solved = time.perf_counter()
        atoms = by_name(symbols)
        supports = None
        if program is not None:
            supports = kb.proofs.supports(ctl, program, chosen, proof_goals(atoms))
    except RuntimeError as exc:
        raise SolveError(f"clingo failed on event k={k}: {exc}") from exc
    end = time.perf_counter()
    return Answer(atoms, (solved - start) * 1000, mode, supports, (end - solved) * 1000)


def by_name(symbols: Atoms) -> dict[str, Atoms]:
    """Shown atoms grouped by predicate name, in the solver's order."""
    atoms: dict[str, Atoms] = {}
    for symbol in symbols:
        atoms.setdefault(symbol.name, []).append(symbol)
    return atoms


def proof_goals(atoms: dict[str, list[clingo.Symbol]]) -> dict[str, clingo.Symbol]:
    """The atoms that prove `current` and `next` (step 1 of the look-ahead, which the unrolled
    program names apart and shows as choose/3)."""
    out = {"current": atoms["current"][0]} if atoms.get("current") else {}
    for c in atoms.get("choose", []):
        if c.arguments[0].number == 1:
            out["next"] = clingo.Function(step_name("choose", 1), c.arguments)
    return out


# ---- decoding ------------------------------------------------------------------------


class _Decoder:
    def __init__(self, kb: KnowledgeBase, table: SymbolTable):
        self.unit = int(kb.library.constants["sigma_unit"]) * 1000
        self.table = table

    def args(self, args: clingo.Symbol) -> list[str]:
        return [self.table.to_id[str(a)] for a in args.arguments]

    def score(self, units: int) -> float:
        return round(units / self.unit, 4)

    def instance(self, name: clingo.Symbol, args: clingo.Symbol, **extra: Any) -> dict[str, Any]:
        return {"primitive": name.name, "args": self.args(args), **extra}

    def relation(self, ty: clingo.Symbol, a: clingo.Symbol, b: clingo.Symbol, v: clingo.Symbol) -> dict[str, Any]:
        return {"type": ty.name, "subject": self.table.to_id[str(a)], "object": self.table.to_id[str(b)],
                "value": value_from_asp(v.name, ty.name)}

    def evidence(self, atoms: list[clingo.Symbol], step: int) -> list[dict[str, Any]]:
        """The satisfied conditions behind a decision: evidence(T, Ph, Ty, A, B, V, W)."""
        found = [{"phase": e.arguments[1].name, **self.relation(*e.arguments[2:6]),
                  "confidence": e.arguments[6].number / 1000} for e in atoms if e.arguments[0].number == step]
        return sorted(found, key=lambda r: (r["phase"] != "pre", r["type"], r["subject"], r["object"]))


def _idle(**extra: Any) -> dict[str, Any]:
    return {"primitive": IDLE, "args": [], "score": 0.0, **extra}


def decode(answer: Answer, kb: KnowledgeBase, table: SymbolTable, k: int, options: Options) -> dict[str, Any]:
    """One event's decision: current, alternatives, next and the rollout."""
    d = _Decoder(kb, table)

    def objective(c: clingo.Symbol) -> int:  # candidate(P, Args, X, Y): X = 2 sigma, Y = alpha A_u
        return c.arguments[2].number + 2 * c.arguments[3].number

    ranked = sorted(answer.of("candidate"), key=lambda c: (-objective(c), str(c)))
    chosen = answer.of("current")[0].arguments[:2] if answer.of("current") else None
    current = next((d.instance(*c.arguments[:2], score=d.score(objective(c) // 2), k=k,
                               sigma=d.score(c.arguments[2].number // 2), evidence=d.evidence(answer.of("evidence"), 0))
                    for c in ranked if c.arguments[:2] == chosen), _idle(k=k))
    alternatives = [d.instance(*c.arguments[:2], score=d.score(objective(c) // 2))
                    for c in ranked if c.arguments[:2] != chosen][: options.top_k]

    gains: dict[int, dict[str, int]] = {}
    for g in answer.of("gain"):
        step, part, x = g.arguments[0].number, g.arguments[1], g.arguments[2].number
        parts = gains.setdefault(step, {"sigma": 0, "prior": 0, "affordance": 0})
        parts[part.name] += x
    effects: dict[int, list[dict[str, str]]] = {}
    for e in answer.of("effect"):
        effects.setdefault(e.arguments[0].number, []).append(d.relation(*e.arguments[1:]))
    steps = {c.arguments[0].number: c for c in answer.of("choose")}
    last = options.steps
    rollout = []
    for step in range(1, last + 1):
        if step not in steps:
            rollout.append({"step": step, **_idle(), "effects": []})
            continue
        g = gains.get(step, {"sigma": 0, "prior": 0, "affordance": 0})
        rollout.append({"step": step, **d.instance(*steps[step].arguments[1:],
                        score=d.score(sum(g.values())), sigma=d.score(g["sigma"]), prior=d.score(g["prior"]),
                        evidence=d.evidence(answer.of("evidence"), step)),
                        "effects": sorted(effects.get(step, []), key=lambda r: tuple(r.values()))})
    nxt = {key: value for key, value in rollout[0].items() if key not in ("step", "effects")}
    roles: dict[str, list[str]] = {}
    for r in answer.of("role"):
        roles.setdefault(table.to_id[str(r.arguments[0])], []).append(r.arguments[1].name)
    return {"current": current, "next": nxt, "alternatives": alternatives,
            "rollout": rollout[: options.horizon], "rollout_mode": answer.rollout,
            "roles": {o: sorted(r) for o, r in sorted(roles.items())}}


def segments(per_event: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's Phi: consecutive events with the same current instance merged."""
    out: list[dict[str, Any]] = []
    for event in per_event:
        cur = event["current"]
        if out and out[-1]["primitive"] == cur["primitive"] and out[-1]["args"] == cur["args"]:
            out[-1]["to_k"] = event["k"]
        else:
            out.append({"primitive": cur["primitive"], "args": cur["args"], "from_k": event["k"], "to_k": event["k"]})
    return out


class Reasoner:
    """Decides event chains against one loaded knowledge base."""

    def __init__(self, kb: KnowledgeBase):
        self.kb = kb

    def decide_event(self, chain: EventChain, k: int, options: Options = Options(),
                     table: SymbolTable | None = None) -> dict[str, Any]:
        table = table or SymbolTable.of(chain)
        categories = {category_constant(o.category) for o in chain.objects}
        rollout = "greedy" if len(chain.objects) > options.joint_limit else options.rollout
        answer = solve_event(self.kb, decision_facts(chain, k, table, confidence="confidence" not in options.ablate),
                             options, k, categories, rollout=rollout)
        decision = decode(answer, self.kb, table, k, options)
        if answer.supports is not None:
            decision["explanation"] = explain(self.kb.proofs, answer.supports, decision, proof_goals(answer.atoms),
                                              chain, table, k, self.kb.library)
        return decision

    def decide(self, chain: EventChain, options: Options = Options()) -> dict[str, Any]:
        """The response of CONTRACT section 3 for the last event (`explanation` where asked for)."""
        table = SymbolTable.of(chain)
        last = len(chain.events) - 1
        ks = range(last + 1) if options.per_event else [last]
        # earlier events report current and next only; a greedy next does not depend on the
        # steps after it, so they need no look-ahead beyond step 1
        early = replace(options, horizon=1 if options.rollout == "greedy" else options.horizon, explain=False)
        decisions = [self.decide_event(chain, k, options if k == last else early, table) for k in ks]
        final = decisions[-1]
        per_event = [{"k": k, "current": dec["current"], "next": dec["next"]} for k, dec in zip(ks, decisions)]
        return {**final, "segments": segments(per_event), "per_event": per_event, "domain": chain.domain}
