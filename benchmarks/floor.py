"""Where one decision's time goes, and what of it a long-lived Control could save.

    python benchmarks/floor.py [--family busy] [--sizes 10 40] [--events 8] [--horizon 3]

For each N, the events of one scene (kb.testing.scenes) are decided step by step as
kb.reasoner.decided_control does, each step timed in CPU ms of this process (p50 over the events):
writing the facts, a fresh Control, adding the compiled rules (ASTs) and the static facts
(backend), adding the event's facts (text), grounding, solving. Then the grounding of the same
program with no objects at all: gringo's fixed cost of preparing and instantiating the rules over
the static facts, which is the most that grounding the rules once could save. The sum of the
Control, rules, static facts and that fixed grounding is the bound on what any long-lived Control
(rules grounded once, each event's facts added as a new part) saves per event: it still grounds
every rule over each event's relations and solves. Prints figures; nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import clingo

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb import KnowledgeBase, Options, parse_chain
from kb.facts import decision_facts
from kb.schema import SymbolTable, category_constant
from kb.testing.scenes import FAMILIES, scene

STEPS = ("facts", "control", "rules", "static", "add facts", "ground", "solve")


def pieces(kb: KnowledgeBase, facts: str, categories: set[str], steps: int) -> dict[str, float]:
    out: dict[str, float] = {}
    clock = time.process_time()

    def tick(name: str) -> None:
        nonlocal clock
        now = time.process_time()
        out[name] = (now - clock) * 1000
        clock = now

    ctl = clingo.Control(["--warn=none", "-c", "rollout=greedy"])
    tick("control")
    kb.compiled.load_into(ctl, (), steps)  # the rules and the static facts of no category
    tick("rules")
    with ctl.backend() as backend:
        for category in categories:
            for symbol in kb.compiled.by_category.get(category, ()):
                backend.add_rule([backend.add_atom(symbol)])
    tick("static")
    ctl.add("base", [], facts)
    tick("add facts")
    ctl.ground([("base", [])])
    tick("ground")
    ctl.solve(on_model=lambda m: None)
    tick("solve")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--family", default="busy", choices=FAMILIES)
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 40])
    p.add_argument("--events", type=int, default=8)
    p.add_argument("--horizon", type=int, default=3)
    args = p.parse_args()
    kb = KnowledgeBase.load("kitchen")
    steps = Options(horizon=args.horizon).steps
    print(f"{args.family}, H={args.horizon}, CPU ms p50 over {args.events} events")
    print(f"{'N':>3} " + " ".join(f"{s:>9}" for s in STEPS) + f" {'total':>7} {'fixed':>7} {'bound':>7}")
    for n in args.sizes:
        chain = parse_chain(scene(args.family, n, args.events))
        table = SymbolTable.of(chain)
        categories = {category_constant(o.category) for o in chain.objects}
        rows: list[dict[str, float]] = []
        for k in range(len(chain.events)):
            t = time.process_time()
            facts = decision_facts(chain, k, table)
            row = {"facts": (time.process_time() - t) * 1000, **pieces(kb, facts, categories, steps)}
            rows.append(row)
        fixed = statistics.median(pieces(kb, "", set(), steps)["ground"] for _ in range(len(chain.events)))
        p50 = {s: statistics.median(r[s] for r in rows) for s in STEPS}
        total = sum(p50.values())
        bound = p50["control"] + p50["rules"] + p50["static"] + fixed
        print(f"{n:>3} " + " ".join(f"{p50[s]:>7.2f}ms" for s in STEPS)
              + f" {total:>5.1f}ms {fixed:>5.1f}ms {bound:>5.1f}ms ({bound / total:.0%} of the total)", flush=True)


if __name__ == "__main__":
    main()
