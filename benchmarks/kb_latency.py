"""Per-event decision latency of the clingo reasoner, next to the numpy reference.

    python benchmarks/kb_latency.py [--reps 5] [--sizes 3 5 10 20 40] [--horizons 0 1 3 5]
                                    [--explain-sizes 3 10 40]

Scene: kb.testing.scenes.pick_and_place(N): a hand picks a cup off a table among N-3 resting
distractors, every pair carrying all three relations (the dense case); 7 events.
Each event is timed end to end (facts, fresh Control, grounding, solving, decoding).
The numpy reference is timed for its decision (states, sigma, argmax, greedy rollout)
on bindings it prepared beforehand. Then the same events early and late in a 700-event
chain, to show that history does not cost. Last, the cost of the explanation (proof
trees, trace, text) at H=3: decisions with and without it, alternated in one loop, the
added latency as a share of the decision, and the proof size in nodes (current + next).
Prints figures; nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.explain.supports import tree_size
from kb.schema import SymbolTable
from kb.testing.reference import ReferenceDecision, greedy
from kb.testing.scenes import pick_and_place


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=5, help="passes over the 7 events")
    p.add_argument("--sizes", type=int, nargs="+", default=[3, 5, 10, 20, 40])
    p.add_argument("--horizons", type=int, nargs="+", default=[0, 1, 3, 5])
    p.add_argument("--explain-sizes", type=int, nargs="+", default=[3, 10, 40])
    args = p.parse_args()

    kb = KnowledgeBase.load("kitchen")
    reasoner = Reasoner(kb)
    print(f"{'N':>3} {'H':>2} {'clingo p50':>11} {'p99':>8} {'numpy p50':>10} {'ratio':>6}")
    for n in args.sizes:
        chain = parse_chain(pick_and_place(n))
        events = range(len(chain.events))
        table = SymbolTable.of(chain)
        roles = reasoner.decide_event(chain, 0, Options(horizon=1)).roles
        reference = ReferenceDecision(kb.library, chain, {table.to_asp[o]: set(r) for o, r in roles.items()})
        for h in args.horizons:
            options = Options(horizon=h)
            for k in events:  # warm-up
                reasoner.decide_event(chain, k, options, table)
            solver, numpy = [], []
            for _ in range(args.reps):
                for k in events:
                    t = time.perf_counter()
                    reasoner.decide_event(chain, k, options, table)
                    solver.append((time.perf_counter() - t) * 1000)
                    t = time.perf_counter()
                    greedy(reference, k, max(1, h))
                    numpy.append((time.perf_counter() - t) * 1000)
            s50, n50 = statistics.median(solver), statistics.median(numpy)
            print(f"{n:>3} {h:>2} {s50:>9.2f}ms {percentile(solver, 0.99):>6.2f}ms {n50:>8.2f}ms {s50 / n50:>6.1f}")
            sys.stdout.flush()

    # the cost of an event does not depend on how many came before it
    long = parse_chain(pick_and_place(10, events=700))
    table = SymbolTable.of(long)
    for first in (0, 693):
        times = []
        for _ in range(args.reps):
            for k in range(first, first + 7):
                t = time.perf_counter()
                reasoner.decide_event(long, k, Options(horizon=3), table)
                times.append((time.perf_counter() - t) * 1000)
        print(f"history: events {first}..{first + 6} of a 700-event chain (N=10, H=3): "
              f"p50 {statistics.median(times):.2f}ms")

    explain_table(reasoner, args.explain_sizes, args.reps)


def explain_table(reasoner: Reasoner, sizes: list[int], reps: int) -> None:
    kb = reasoner.kb
    t = time.perf_counter()
    kb.proofs  # noqa: B018 -- prepared once per knowledge base, on the first explained decision
    print(f"\nexplanation (H=3); prepared once per KB in {(time.perf_counter() - t) * 1000:.0f}ms")
    print(f"{'N':>3} {'decision p50':>13} {'explained p50':>14} {'added':>7} {'nodes p50':>10} {'max':>5}")
    plain, explained = Options(horizon=3), Options(horizon=3, explain=True)
    for n in sizes:
        chain = parse_chain(pick_and_place(n))
        table = SymbolTable.of(chain)
        events = range(len(chain.events))
        for k in events:  # warm-up
            reasoner.decide_event(chain, k, explained, table)
        without, with_, nodes = [], [], []
        for _ in range(reps):
            for k in events:
                t = time.perf_counter()
                reasoner.decide_event(chain, k, plain, table)
                without.append((time.perf_counter() - t) * 1000)
                t = time.perf_counter()
                ex = reasoner.decide_event(chain, k, explained, table).explanation
                with_.append((time.perf_counter() - t) * 1000)
                nodes.append(sum(tree_size(tree) for tree in (ex.proof, ex.proof_next) if tree))
        a, b = statistics.median(without), statistics.median(with_)
        print(f"{n:>3} {a:>11.2f}ms {b:>12.2f}ms {(b - a) / a:>6.0%} {statistics.median(nodes):>10.0f} "
              f"{max(nodes):>5}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
