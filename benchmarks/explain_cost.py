"""Where the explanation's time goes, one step at a time, next to the decision it explains.

    python benchmarks/explain_cost.py [--families friendly resting busy hands] [--sizes 10] [--reps 6]

Scenes: the synthetic families of kb.testing.scenes.scene(family, N) (friendly by default), H=3,
every event, as benchmarks/kb_latency.py. Each
row is a p50 over events x reps, in CPU ms of this process; each step runs in a decided Control of its own, as
kb.reasoner.decided leaves it (fresh Control, ground, solved):

  decision   the plain decision, end to end (Reasoner.decide_event, explain off)
  step       a ground call of one fact in the decided Control: what any second step costs
  prepare    the rewriting (kb.explain.proof) added and ground with no goal: nothing is derived, so
             this is its fixed cost, gringo preparing the statements that can fire in this decided
             program (ProofProgram.live: 116 of 150 in the kitchen domain at H=3, N=10)
  derive     the same with the goals (current and next), minus `prepare`: the rule instances
  solve      the re-solve with the decided choices assumed (kb.explain.supports.reproduce)
  read       Supports.read of the shown atoms
  trees      levels, both proof trees, trace and text (kb.explain.explainer.explain)
  added      the explained decision minus the plain one, end to end (as kb_latency.py)

and the rule instances derived per decision against the supports the trees expand.
Prints figures; nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from functools import partial
from pathlib import Path
from typing import Any

import clingo

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.explain.explainer import KEEP, explain
from kb.explain.supports import Supports, reproduce
from kb.facts import decision_facts
from kb.reasoner import Answer, by_name, decided_control, decode, proof_goals
from kb.schema import SymbolTable, category_constant
from kb.testing.scenes import FAMILIES, scene

ROWS = ("decision", "step", "prepare", "derive", "solve", "read", "trees", "added")


def ms(since: float) -> float:
    """CPU ms of this process since ``since`` (a time.process_time()): the machine is shared, and
    CPU time is what a step costs, wall time adds the load."""
    return (time.process_time() - since) * 1000


def expanded(node: dict[str, Any]) -> int:
    """The supports a tree shows: nodes with a rule, expanded where they are (not shared)."""
    here = 1 if node.get("rule") and not node.get("shared") else 0
    return here + sum(expanded(c) for c in node.get("children", ()))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=[10])
    p.add_argument("--families", nargs="+", default=["friendly"], choices=FAMILIES)
    p.add_argument("--reps", type=int, default=6, help="passes over the 7 events")
    args = p.parse_args()

    kb = KnowledgeBase.load("kitchen")
    reasoner = Reasoner(kb, memo_entries=0)  # every decision solved (the memo would answer the plain one)
    plain, explained = Options(horizon=3), Options(horizon=3, explain=True)
    program = kb.proofs.program(3)
    print(f"{'family':>9} {'N':>3} " + " ".join(f"{r:>9}" for r in ROWS) + f" {'ratio':>6} {'derived':>8} {'shown':>6}")
    for family, n in ((f, n) for f in args.families for n in args.sizes):
        chain = parse_chain(scene(family, n))
        table = SymbolTable.of(chain)
        categories = {category_constant(o.category) for o in chain.objects}
        times: dict[str, list[float]] = defaultdict(list)
        derived, shown = [], []
        for rep in range(args.reps + 1):  # the first pass warms up
            for k in range(len(chain.events)):
                facts = decision_facts(chain, k, table)
                decided = partial(decided_control, kb, facts, explained, k, categories, "greedy", program)

                t = time.process_time()
                reasoner.decide_event(chain, k, plain, table)
                decision = ms(t)
                t = time.process_time()
                reasoner.decide_event(chain, k, explained, table)
                added = ms(t) - decision

                ctl, _, _ = decided()
                t = time.process_time()
                ctl.add("one_fact", [], "__one_fact.")
                ctl.ground([("one_fact", [])])
                step = ms(t)

                ctl, _, _ = decided()
                t = time.process_time()
                program.add_to(ctl, [clingo.Function("nothing_to_explain")], KEEP)
                prepare = ms(t)

                ctl, symbols, chosen = decided()
                atoms = by_name(symbols)
                goals = proof_goals(atoms)
                t = time.process_time()
                program.add_to(ctl, goals.values(), KEEP)
                derive = ms(t) - prepare
                t = time.process_time()
                found = reproduce(program, ctl, chosen)
                solve = ms(t)
                t = time.process_time()
                supports = Supports.read(found, program.sources, set(KEEP))
                read = ms(t)
                decided = decode(Answer(atoms, 0.0, "greedy", supports), kb, table, k, explained)
                t = time.process_time()
                ex = explain(kb.proofs, supports, decided, goals, chain, table, k, kb.library)
                trees = ms(t)
                if rep:
                    for row, value in zip(ROWS, (decision, step, prepare, derive, solve, read, trees, added)):
                        times[row].append(value)
                    derived.append(sum(len(s) for s in supports.of.values()))
                    shown.append(sum(expanded(tree) for tree in (ex.proof, ex.proof_next) if tree))
        p50 = {row: statistics.median(values) for row, values in times.items()}
        print(f"{family:>9} {n:>3} " + " ".join(f"{p50[r]:>9.2f}" for r in ROWS)
              + f" {p50['added'] / p50['decision']:>6.0%}"
              f" {statistics.median(derived):>8.0f} {statistics.median(shown):>6.0f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
