"""Per-event decision latency of the clingo reasoner on scenes that look like perception's output.

    python benchmarks/kb_latency.py [--families friendly resting busy hands clip metaworld]
                                    [--sizes 10 20 40 80] [--horizons 3] [--reps 3] [--big-reps 1]
                                    [--explain-sizes 10 40] [--history 1000] [--growing 10 40]
                                    [--domain kitchen] [--rules FILE.lp ...]

Families (kb.testing.scenes; every pair of objects carries all three relations, the dense case):
  friendly   a hand picks a cup off a table among resting distractors, touching nothing else
  resting    the same, the hand resting on the table throughout
  busy       resting, and about one pair of distractors in ten changes at every event
  hands      three hands on the table, each picking and placing its own cup, a phase apart
  clip       the chain perception makes of the bundled clip (perception/examples), padded to N
             with distractors resting on its support, a tenth of their pairs changing (scenes.padded)
  metaworld  the simulator relations (truth path) of a cached Meta-World pick-place episode
             (~/.cache/esec-lam/metaworld; skipped with a note where absent), padded the same way

Per family and N: the decision end to end (facts, Control, grounding, solving, decoding) as CPU
time of this process (the machine is shared: CPU time is what the decision costs, wall time what
the load adds; both are printed), next to the numpy reference (kb.testing.reference: its
decision on bindings prepared beforehand; skipped above N=40, where its brute force of every
binding takes seconds) and to clingo on the facts alone (what `esec-lam kb facts` writes, read,
ground and solved with no rules: the floor of any ASP design), and the rule instances the
relevance filter lets through (instance/2) and the atoms one decision grounds at each H.
``--domain`` and ``--rules`` (files added on top, as ``esec-lam infer --rules``: e.g.
kb/domains/tabletop/learned/metaworld.lp) choose the knowledge base (the numpy reference decides hand-written libraries
only: skipped with a learned one). Then events early and late in a long chain, the explanation's cost
per family, and a chain re-sent with one more event each time (what a client of
``/v1/infer`` does with a growing chain: every request decides every event) with the decision memo
(kb.memo) off and on, in the same run. Every other figure is measured with the memo off, so that
each decision is solved. Prints figures; nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import clingo

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.explain.supports import tree_size
from kb.facts import decision_facts
from kb.knowledge import domain_files
from kb.reasoner import decided_control, solve_event
from kb.schema import EventChain, SymbolTable, category_constant
from kb.testing.reference import ReferenceDecision, greedy
from kb.testing.scenes import FAMILIES, padded, scene

PERCEIVED = ("clip", "metaworld")
NUMPY_LIMIT = 40


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def timed(fn: Callable[..., Any], *args: Any) -> tuple[float, float, Any]:
    """CPU and wall milliseconds of fn(*args), and its result."""
    c, w = time.process_time(), time.perf_counter()
    out = fn(*args)
    return (time.process_time() - c) * 1000, (time.perf_counter() - w) * 1000, out


def facts_alone(facts: str) -> None:
    """clingo on the facts of one decision with no rules: read, ground, solve."""
    ctl = clingo.Control(["--warn=none"])
    ctl.add("base", [], facts)
    ctl.ground([("base", [])])
    ctl.solve()


def perceived_chains(names: list[str], clip: str | None) -> dict[str, dict[str, Any]]:
    """The perceived chains the families ``names`` pad (a note for each that cannot be had)."""
    out: dict[str, dict[str, Any]] = {}
    if "clip" in names:
        if clip:
            out["clip"] = json.loads(Path(clip).read_text())
        else:
            from service.pipeline import read_input  # perceives the bundled clip (MediaPipe hands)
            out["clip"] = read_input(None).document
    if "metaworld" in names:
        try:
            from evaluation.datasets.metaworld import cache_dir, record_episode
            from evaluation.episodes import event_chain_of
            cache = cache_dir()
            if not any(cache.glob("pick-place_s0_*.json")):
                raise FileNotFoundError(f"no cached pick-place episode under {cache}")
            out["metaworld"] = event_chain_of(record_episode("pick-place", 0), "truth").document()
        except (ImportError, FileNotFoundError) as exc:
            print(f"metaworld: skipped ({exc})")
    return out


def chains(families: list[str], sizes: list[int], perceived: dict[str, dict[str, Any]],
           events: int) -> Iterator[tuple[str, int, EventChain]]:
    for family in families:
        for n in sizes:
            if family in PERCEIVED:
                if family not in perceived:
                    continue
                document = padded(perceived[family], n)
                document = {**document, "events": document["events"][:events]}
            else:
                document = scene(family, n, events)
            yield family, n, parse_chain(document)


def instances(kb: KnowledgeBase, chain: EventChain, table: SymbolTable) -> int:
    """The instances the relevance filter lets through, median over the events."""
    categories = {category_constant(o.category) for o in chain.objects}
    counts = [len(solve_event(kb, decision_facts(chain, k, table), Options(horizon=1), k, categories,
                              show="#show instance/2.").of("instance")) for k in range(len(chain.events))]
    return round(statistics.median(counts))


def atoms(kb: KnowledgeBase, chain: EventChain, table: SymbolTable, options: Options) -> int:
    """The atoms one decision grounds (base program and look-ahead), median over the events."""
    categories = {category_constant(o.category) for o in chain.objects}
    counts = []
    for k in range(len(chain.events)):
        ctl = decided_control(kb, decision_facts(chain, k, table), options, k, categories)[0]
        counts.append(len(ctl.symbolic_atoms))  # (the Control held while its atoms are counted)
    return round(statistics.median(counts))


def latency(reasoner: Reasoner, args: argparse.Namespace, perceived: dict[str, dict[str, Any]]) -> None:
    kb = reasoner.kb
    print(f"{'family':>9} {'N':>3} {'H':>2} {'inst':>5} {'atoms':>7} {'cpu p50':>9} {'p99':>8} {'wall p50':>9} "
          f"{'facts':>7} {'x':>5} {'numpy':>7} {'x':>5}")
    for family, n, chain in chains(args.families, args.sizes, perceived, args.events):
        table = SymbolTable.of(chain)
        events = range(len(chain.events))
        count = instances(kb, chain, table)
        reference = None
        if n <= NUMPY_LIMIT and not kb.library.learned:
            roles = reasoner.decide_event(chain, 0, Options(horizon=1)).roles
            reference = ReferenceDecision(kb.library, chain, {table.to_asp[o]: set(r) for o, r in roles.items()})
        reps = args.reps if n <= NUMPY_LIMIT else args.big_reps
        for h in args.horizons:
            options = Options(horizon=h)
            reasoner.decide_event(chain, 0, options, table)  # warm-up
            cpu, wall, floor, numpy = [], [], [], []
            for _ in range(reps):
                for k in events:
                    c, w, _ = timed(reasoner.decide_event, chain, k, options, table)
                    cpu.append(c)
                    wall.append(w)
                    facts = decision_facts(chain, k, table)
                    floor.append(timed(facts_alone, facts)[0])
                    if reference is not None:
                        numpy.append(timed(greedy, reference, k, max(1, h))[0])
            c50, f50 = statistics.median(cpu), statistics.median(floor)
            ref = (f"{statistics.median(numpy):>5.2f}ms {c50 / statistics.median(numpy):>5.1f}" if numpy
                   else f"{'-':>7} {'-':>5}")
            grounded = atoms(kb, chain, table, options)
            print(f"{family:>9} {n:>3} {h:>2} {count:>5} {grounded:>7} {c50:>7.2f}ms {percentile(cpu, 0.99):>6.1f}ms "
                  f"{statistics.median(wall):>7.2f}ms {f50:>5.2f}ms {c50 / f50:>5.1f} {ref}")
            sys.stdout.flush()


def history(reasoner: Reasoner, length: int, reps: int) -> None:
    """The cost of an event does not depend on how many came before it."""
    long = parse_chain(scene("busy", 10, events=length))
    table = SymbolTable.of(long)
    for first in (0, length - 10):
        cpu = [timed(reasoner.decide_event, long, k, Options(horizon=3), table)[0]
               for _ in range(reps) for k in range(first, first + 10)]
        print(f"history: events {first}..{first + 9} of a {length}-event busy chain (N=10, H=3): "
              f"cpu p50 {statistics.median(cpu):.2f}ms")


def growing(kb: KnowledgeBase, sizes: list[int], events: int, reps: int) -> None:
    """A busy chain decided as a whole (per_event, H=3) after each of its events, memo off and on."""
    print(f"\ngrowing chain: busy, {events} events, decide(chain[:j]) for j = 1..{events} (per_event, H=3), "
          "CPU ms per request")
    print(f"{'N':>3} {'memo off':>9} {'memo on':>9} {'x':>5} {'hits':>5}")
    for n in sizes:
        document = scene("busy", n, events)
        prefixes = [parse_chain({**document, "events": document["events"][:j]}) for j in range(1, events + 1)]
        off, on = [], []
        for _ in range(reps):
            memo = Reasoner(kb)  # a fresh memo per pass: the first pass's figures, repeated
            plain = Reasoner(kb, memo_entries=0)
            for chain in prefixes:
                off.append(timed(plain.decide, chain, Options(horizon=3))[0])
                on.append(timed(memo.decide, chain, Options(horizon=3))[0])
        a, b = statistics.mean(off), statistics.mean(on)
        print(f"{n:>3} {a:>7.1f}ms {b:>7.1f}ms {a / b:>5.1f} {memo.memo.hits:>5}")
        sys.stdout.flush()


def explain_table(reasoner: Reasoner, args: argparse.Namespace, perceived: dict[str, dict[str, Any]]) -> None:
    kb = reasoner.kb
    t = time.perf_counter()
    kb.proofs  # noqa: B018 -- prepared once per knowledge base, on the first explained decision
    print(f"\nexplanation (H=3); prepared once per KB in {(time.perf_counter() - t) * 1000:.0f}ms")
    print(f"{'family':>9} {'N':>3} {'decision':>9} {'explained':>10} {'added':>6} {'nodes p50':>10} {'max':>5}")
    plain, explained = Options(horizon=3), Options(horizon=3, explain=True)
    for family, n, chain in chains(args.families, args.explain_sizes, perceived, args.events):
        table = SymbolTable.of(chain)
        reasoner.decide_event(chain, 0, explained, table)  # warm-up
        without, with_, nodes = [], [], []
        for _ in range(args.reps if n <= NUMPY_LIMIT else args.big_reps):
            for k in range(len(chain.events)):
                without.append(timed(reasoner.decide_event, chain, k, plain, table)[0])
                c, _, decision = timed(reasoner.decide_event, chain, k, explained, table)
                with_.append(c)
                ex = decision.explanation
                nodes.append(sum(tree_size(tree) for tree in (ex.proof, ex.proof_next) if tree))
        a, b = statistics.median(without), statistics.median(with_)
        print(f"{family:>9} {n:>3} {a:>7.2f}ms {b:>8.2f}ms {(b - a) / a:>6.0%} {statistics.median(nodes):>10.0f} "
              f"{max(nodes):>5}")
        sys.stdout.flush()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--families", nargs="+", default=[*FAMILIES, *PERCEIVED], choices=[*FAMILIES, *PERCEIVED])
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 40, 80])
    p.add_argument("--horizons", type=int, nargs="+", default=[3])
    p.add_argument("--reps", type=int, default=3, help="passes over the events, N <= 40")
    p.add_argument("--big-reps", type=int, default=1, help="passes over the events, N > 40")
    p.add_argument("--events", type=int, default=7, help="events per chain")
    p.add_argument("--explain-sizes", type=int, nargs="*", default=[10, 40])
    p.add_argument("--history", type=int, default=1000, help="length of the long chain (0: skip)")
    p.add_argument("--growing", type=int, nargs="*", default=[10, 40], help="sizes of the growing chain")
    p.add_argument("--clip", help="an esec/1 chain of the bundled clip, perceived before (default: perceive it)")
    p.add_argument("--domain", default="kitchen", help="the knowledge base's domain")
    p.add_argument("--rules", type=Path, action="append", default=[],
                   help="a rule file added on top of the domain (repeatable), e.g. "
                        "kb/domains/tabletop/learned/metaworld.lp")
    args = p.parse_args()

    kb = KnowledgeBase.from_files(args.domain, [*domain_files(args.domain), *args.rules])
    reasoner = Reasoner(kb, memo_entries=0)  # every decision solved
    perceived = perceived_chains(args.families, args.clip)
    latency(reasoner, args, perceived)
    if args.history:
        history(reasoner, args.history, args.reps)
    if args.explain_sizes:
        explain_table(reasoner, args, perceived)
    if args.growing:
        growing(reasoner.kb, args.growing, args.events, args.reps)


if __name__ == "__main__":
    main()
