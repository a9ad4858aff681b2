"""The reasoner: an event chain in, a decision out (CONTRACT section 3).

Each event is decided by a fresh ``clingo.Control`` that sees only the states of
events k-1 and k (and, for a learned library with history conditions, a summary of the events
before them, one fact per relation value: kb.facts.past_of), so the solver's cost of an event does
not grow with the chain (a single
long-lived Control accumulating events slows down and grows without bound). Within
one decision the look-ahead (parts ``step(i, h)`` and ``carry(i)`` of lookahead.lp,
unrolled by kb.compile) is grounded with the base program in one call and solved once.
The answer's atoms are read through kb.asp.atoms and decoded into the typed decision of
kb.decision.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import clingo

from kb.asp import atoms
from kb.asp.atoms import Choose, read
from kb.compile import MAX_STEPS, step_name
from kb.decision import (
    Current,
    Decision,
    Effect,
    EventDecision,
    EventSummary,
    Evidence,
    Instance,
    Step,
    segments,
)
from kb.errors import GroundTimeout, SolveError, SolveTimeout, Unsatisfiable
from kb.explain.explainer import explain
from kb.explain.proof import ProofProgram
from kb.explain.supports import Supports
from kb.facts import Past, decision_facts, past_of
from kb.knowledge import KnowledgeBase
from kb.memo import DEFAULT_ENTRIES, Memo, memo_key
from kb.schema import EventChain, SymbolTable, category_constant
from kb.scoring import DEFAULT_SCORING
from kb.scoring import check as check_scoring
from kb.vocabulary import IDLE, value_from_asp

RolloutMode = Literal["greedy", "joint"]
Atoms = Sequence[clingo.Symbol]
#: the switches of the paper's ablation (evaluation, experiment 4): what each turns off
ABLATIONS: dict[str, str] = {
    "confidence": "every observed relation and object counts with confidence 1",
    "affordance": "no affordance cue term (alpha = 0)",
    "roles": "every object fills every argument slot (roles=off)",
    "primitives": "current is scored on the post-conditions that hold at k alone, pre-conditions "
                  "unused (reasoning=off): a direct state -> action mapping",
}
#: the bounds of the options callers set (0 up to these): the CLI, the query and the session body
MAX_HORIZON = MAX_STEPS
MAX_TOP_K = 50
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
    #: ground in a helper thread and give up after `time_limit` (GroundTimeout): clingo's grounder cannot be
    #: interrupted, so that thread grounds on until it ends or the memory cap stops it, and the process is
    #: to be replaced after such a timeout (the service's workers are). Off, grounding has no time limit.
    bounded_grounding: bool = False
    #: how an observed confidence is scored (kb.scoring): relative to its state's level (default) or
    #: as observed (``paper``, the paper's sigma)
    scoring: str = DEFAULT_SCORING

    def __post_init__(self) -> None:
        if isinstance(self.ablate, str):
            raise ValueError(f"ablate takes a set of names, got the string {self.ablate!r}")
        object.__setattr__(self, "ablate", frozenset(self.ablate))
        if unknown := sorted(self.ablate - ABLATIONS.keys()):
            raise ValueError(f"unknown ablation {', '.join(unknown)}; known: {', '.join(ABLATIONS)}")
        if not 0 <= self.horizon <= MAX_HORIZON:
            raise ValueError(f"horizon must be in 0..{MAX_HORIZON}, got {self.horizon}")
        if self.rollout not in ("greedy", "joint"):
            raise ValueError(f"rollout must be 'greedy' or 'joint', got {self.rollout!r}")
        if not 0 <= self.top_k <= MAX_TOP_K:
            raise ValueError(f"top_k must be in 0..{MAX_TOP_K}, got {self.top_k}")
        check_scoring(self.scoring)
        if self.time_limit <= 0:
            raise ValueError(f"time_limit must be positive, got {self.time_limit}")

    @property
    def early(self) -> Options:
        """The options of the events before the last, which report current and next only: a
        greedy next does not depend on the steps after it, so they need no look-ahead beyond step 1."""
        return replace(self, horizon=1 if self.rollout == "greedy" else self.horizon, explain=False)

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


def _best_model(ctl: clingo.Control, options: Options, k: int, domain: str,
                chosen: Callable[[clingo.Model], list[clingo.Symbol]] | None = None,
                ) -> tuple[Sequence[clingo.Symbol], list[clingo.Symbol]]:
    """The shown atoms of the optimal answer, and the atoms ``chosen`` picks of it."""
    best: list[tuple[Sequence[clingo.Symbol], list[clingo.Symbol]]] = []

    def keep(model: clingo.Model) -> None:  # only the last (optimal) model is kept
        best[:] = [(model.symbols(shown=True), chosen(model) if chosen else [])]

    with ctl.solve(on_model=keep, async_=True) as handle:
        if not handle.wait(options.time_limit):
            handle.cancel()
            raise SolveTimeout(options.time_limit, k)
        result = handle.get()
    if not result.satisfiable or not best:
        raise Unsatisfiable(domain, k)
    return best[-1]


def _ground(ctl: clingo.Control, options: Options, k: int) -> None:
    if not options.bounded_grounding:
        ctl.ground([("base", [])])
        return
    failed: list[BaseException] = []

    def ground() -> None:  # clingo releases the GIL while it grounds, so the caller's thread waits on the clock
        try:
            ctl.ground([("base", [])])
        except BaseException as exc:  # MemoryError where the process's memory cap is hit
            failed.append(exc)

    thread = threading.Thread(target=ground, name=f"ground-k{k}", daemon=True)
    thread.start()
    thread.join(options.time_limit)
    if thread.is_alive():
        raise GroundTimeout(options.time_limit, k)
    if failed:
        raise failed[0]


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
    constants = [f"rollout={mode}", f"scoring={options.scoring}",
                 *(_SWITCHES[a] for a in sorted(options.ablate) if a in _SWITCHES)]
    ctl = clingo.Control(["--warn=none", *(arg for c in constants for arg in ("-c", c))])
    kb.compiled.load_into(ctl, categories if categories is not None else kb.compiled.by_category, options.steps)
    ctl.add("base", [], facts)
    _ground(ctl, options, k)
    pick = program.chosen(ctl) if program is not None else None
    symbols, chosen = _best_model(ctl, options, k, kb.domain, pick)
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


def by_name(symbols: Atoms) -> dict[str, list[clingo.Symbol]]:
    """Shown atoms grouped by predicate name, in the solver's order."""
    atoms: dict[str, list[clingo.Symbol]] = {}
    for symbol in symbols:
        atoms.setdefault(symbol.name, []).append(symbol)
    return atoms


def proof_goals(atoms: dict[str, list[clingo.Symbol]]) -> dict[str, clingo.Symbol]:
    """The atoms that prove `current` and `next` (step 1 of the look-ahead, which the unrolled
    program names apart and shows as choose/3)."""
    out = {"current": atoms["current"][0]} if atoms.get("current") else {}
    for c in read(Choose, atoms):
        if c.step == 1:
            out["next"] = clingo.Function(step_name("choose", 1), c.atom.arguments)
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

    def relation(self, r: atoms.Relation) -> Effect:
        return Effect(type=r.type.name, subject=self.table.to_id[str(r.subject)],
                        object=self.table.to_id[str(r.object)], value=value_from_asp(r.value.name, r.type.name))

    def evidence(self, found: list[atoms.Evidence], step: int) -> list[Evidence]:
        """The satisfied conditions behind the decision of ``step``, pre-conditions first."""
        out = [Evidence(phase=e.phase, **self.relation(e.relation).data(), confidence=e.permille / 1000)
               for e in found if e.step == step]
        return sorted(out, key=lambda r: (r.phase != "pre", r.type, r.subject, r.object))


def _relation_order(r: Effect) -> tuple[str, str, str, str]:
    return r.type, r.subject, r.object, r.value


def decode(answer: Answer, kb: KnowledgeBase, table: SymbolTable, k: int, options: Options) -> EventDecision:
    """One event's decision: current, alternatives, next and the rollout."""
    d = _Decoder(kb, table)
    evidence = read(atoms.Evidence, answer.atoms)
    # ranked as decide.lp ranks them (rank/3: the margin over each primitive's own threshold, on one scale)
    margin = {r.instance: r.margin for r in read(atoms.Rank, answer.atoms)}
    ranked = sorted(read(atoms.Candidate, answer.atoms), key=lambda c: (-margin[c.instance], str(c.atom)))
    chosen = next((c.instance for c in read(atoms.Current, answer.atoms)), None)
    current = next((Current(primitive=c.primitive.name, args=d.args(c.args), score=d.score(c.objective // 2), k=k,
                            sigma=d.score(c.sigma2 // 2), evidence=d.evidence(evidence, 0))
                    for c in ranked if c.instance == chosen), Current(primitive=IDLE, args=[], score=0.0, k=k))
    alternatives = [Instance(primitive=c.primitive.name, args=d.args(c.args), score=d.score(c.objective // 2))
                    for c in ranked if c.instance != chosen][: options.top_k]

    gains: dict[int, dict[str, int]] = {}
    for g in read(atoms.Gain, answer.atoms):
        parts = gains.setdefault(g.step, {"sigma": 0, "prior": 0, "affordance": 0, "next": 0})
        parts[g.part] += g.units
    effects: dict[int, list[Effect]] = {}
    for e in read(atoms.Effect, answer.atoms):
        effects.setdefault(e.step, []).append(d.relation(e.relation))
    steps = {c.step: c for c in read(Choose, answer.atoms)}
    rollout = []
    for step in range(1, options.steps + 1):
        if step not in steps:
            rollout.append(Step(step=step, primitive=IDLE, args=[], score=0.0, effects=[]))
            continue
        part = gains.get(step, {"sigma": 0, "prior": 0, "affordance": 0, "next": 0})
        rollout.append(Step(step=step, primitive=steps[step].primitive.name, args=d.args(steps[step].args),
                            score=d.score(sum(part.values())), sigma=d.score(part["sigma"]),
                            prior=d.score(part["prior"]),
                            evidence=d.evidence(evidence, step),
                            effects=sorted(effects.get(step, []), key=_relation_order)))
    roles: dict[str, list[str]] = {}
    for r in read(atoms.Role, answer.atoms):
        roles.setdefault(table.to_id[str(r.object)], []).append(r.role)
    decision = EventDecision(current=current, next=rollout[0].instance(), alternatives=alternatives,
                             rollout=rollout[: options.horizon], rollout_mode=answer.rollout,
                             roles={o: sorted(r) for o, r in sorted(roles.items())})
    if answer.rollout == "greedy":  # joint mode chooses plans: step 1 alone has no ranking there (left unset)
        first = (steps[1].primitive, steps[1].args) if 1 in steps else None
        runners = sorted((r for r in read(atoms.NextRanked, answer.atoms) if r.step == 1), key=lambda r: r.order)
        decision.next_alternatives = [Instance(primitive=r.primitive.name, args=d.args(r.args), score=d.score(r.units))
                                      for r in runners if r.instance != first][: options.top_k]
    return decision


class Reasoner:
    """Decides event chains against one loaded knowledge base (or the learned library it ships for
    a chain's manipulator, KnowledgeBase.for_chain); the answers of the last ``memo_entries``
    distinct decisions are remembered on their exact facts (kb.memo)."""

    def __init__(self, kb: KnowledgeBase, memo_entries: int = DEFAULT_ENTRIES):
        self.kb = kb
        self.memo = Memo(memo_entries)

    def decide_event(self, chain: EventChain, k: int, options: Options = Options(),
                     table: SymbolTable | None = None, past: Past | None = None) -> EventDecision:
        """Event ``k``'s decision; ``past``: the summary of events 0..k-2 (kb.facts.past_of) where the
        caller has it, made here otherwise."""
        table = table or SymbolTable.of(chain)
        kb = self.kb.for_chain(chain)  # its facts name the categories that chose it: the memo keys hold
        categories = {category_constant(o.category) for o in chain.objects}
        rollout = "greedy" if len(chain.objects) > options.joint_limit else options.rollout
        facts = decision_facts(chain, k, table, confidence="confidence" not in options.ablate, past=past,
                               with_past=kb.library.recalls_history)
        # the categories are in the facts; the explained answers are never kept
        key = None if options.explain else memo_key(facts, options.steps, rollout, sorted(options.ablate),
                                                    options.scoring)
        answer = self.memo.get(key) if key is not None else None
        if answer is None:
            answer = solve_event(kb, facts, options, k, categories, rollout=rollout)
            if key is not None:
                self.memo.put(key, answer)
        decision = decode(answer, kb, table, k, options)
        if answer.supports is not None:
            explanation = explain(kb.proofs, answer.supports, decision, proof_goals(answer.atoms),
                                  chain, table, k, kb.library)
            decision = decision.model_copy(update={"explanation": explanation})
        return decision

    def decide_tail(self, chain: EventChain, from_k: int, options: Options = Options(),
                    table: SymbolTable | None = None) -> tuple[EventDecision, list[EventSummary]]:
        """The last event's decision, and the current and next of every event from ``from_k`` on
        (the earlier ones decided with ``options.early``)."""
        table = table or SymbolTable.of(chain)
        last = len(chain.events) - 1
        early = options.early
        confidence = "confidence" not in options.ablate
        recalls = self.kb.for_chain(chain).library.recalls_history
        first, summaries = min(from_k, last), []
        past: Past = {}
        for k in range(first, last + 1):
            # the summary of the events before k-1, made whole at the first and extended by one event a step
            if recalls:
                past = past_of(chain, k, confidence, upto=past, start=0 if k == first else max(0, k - 2))
            decision = self.decide_event(chain, k, early if k < last else options, table, past)
            summaries.append(decision.summary())
        return decision, summaries

    def decide(self, chain: EventChain, options: Options = Options()) -> Decision:
        """The response of CONTRACT section 3 for the last event (`explanation` where asked for)."""
        decision, per_event = self.decide_tail(chain, 0 if options.per_event else len(chain.events) - 1, options)
        out = Decision(**decision.fields(), segments=segments(per_event), per_event=per_event, domain=chain.domain)
        library = self.library_of(chain)
        return out if library is None else out.model_copy(update={"library": library})

    def library_of(self, chain: EventChain) -> str | None:
        """The learned library the domain ships that decides ``chain`` (KB-root relative, as the
        answer's `library` names it); None where the domain's own rules do (KnowledgeBase.for_chain)."""
        chosen = self.kb.for_chain(chain)
        return None if chosen is self.kb else "/".join(chosen.files[-1].parts[-4:])
