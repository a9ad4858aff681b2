"""Resident memory of one process that decides many events, as a solver worker does.

    python benchmarks/memory.py [--decisions 100000] [--every 5000] [--objects 10] [--horizon 3]
                                [--chain 100] [--memo-entries 0] [--ablate confidence] [--facts-only]
                                [--same-chain]

One Reasoner (the kitchen domain, loaded once) decides ``--decisions`` events in this process, the
way a service worker does between two replacements (``max_tasks_per_worker``): the events of busy
scenes (kb.testing.scenes) of ``--objects`` objects, ``--chain`` events each, a new seed for every
chain, so that relations, confidences and the pairs that change differ from chain to chain and
almost no two decisions see the same facts. The object ids are the same in every chain (clingo
interns every symbol it sees for the life of the process: a stream of ever new ids grows any
clingo process; the service bounds that by replacing its workers). Prints the resident set
(VmRSS) at the start and every ``--every`` decisions, the decisions per second of CPU time, and the
growth over the run against the target (<= 50 MB over 100,000 decisions). Each reading gives the
resident set as it is and what is kept after glibc's ``malloc_trim`` hands the allocator's free pages
back (what a service worker compares with its bound, service.workers); the start and the verdict use
the second. ``--facts-only`` runs clingo
on each event's facts alone (no rules) and ``--ablate confidence`` makes every weight 1000: together
they separate clingo's warm-up, the rules' derived atoms and the interning of new confidence terms.
``--same-chain`` decides the first chain again and again (no new term after its first pass): the
control for a leak per decision, which would grow it as much as new chains do.
Figures only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import clingo

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.serving import rss_mb
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.facts import decision_facts
from kb.schema import SymbolTable
from kb.testing.scenes import scene
from service.workers import trimmed_resident_mb

TARGET_MB = 50.0


def facts_alone(facts: str) -> None:
    ctl = clingo.Control(["--warn=none"])
    ctl.add("base", [], facts)
    ctl.ground([("base", [])])
    ctl.solve()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--decisions", type=int, default=100_000)
    p.add_argument("--every", type=int, default=5000, help="print the resident set every this many decisions")
    p.add_argument("--objects", type=int, default=10)
    p.add_argument("--horizon", type=int, default=3)
    p.add_argument("--chain", type=int, default=100, help="events per chain (a new seed for each)")
    p.add_argument("--domain", default="kitchen")
    p.add_argument("--memo-entries", type=int, default=0, help="the decision memo (kb.memo); off by default: "
                   "every decision is solved")
    p.add_argument("--ablate", nargs="*", default=[], help="ablations (kb.reasoner.ABLATIONS); `confidence` makes "
                   "every weight 1000, so far fewer distinct symbols reach clingo: the control for symbol interning")
    p.add_argument("--facts-only", action="store_true", help="each event's facts alone (`esec-lam kb facts`: "
                   "read, ground, solved in a fresh Control with no rules): what clingo keeps of the symbols it "
                   "has seen, without the rules' derived atoms")
    p.add_argument("--same-chain", action="store_true", help="decide the first chain again and again (memo off "
                   "to solve each time): growth per decision with no new term")
    args = p.parse_args()

    reasoner = Reasoner(KnowledgeBase.load(args.domain), memo_entries=args.memo_entries)
    options = Options(horizon=args.horizon, ablate=frozenset(args.ablate))
    first = parse_chain(scene("busy", args.objects, args.chain, seed=0))
    reasoner.decide_event(first, 0, options)  # the look-ahead's steps are unrolled on first use
    start_mb = trimmed_resident_mb()
    alone = (", facts alone" if args.facts_only else "") + (", the same chain again and again" if args.same_chain
                                                                else "")
    print(f"memory: {args.decisions} decisions, busy scenes of {args.objects} objects, H={args.horizon}, "
          f"{args.chain} events a chain{alone}, ablated: {sorted(args.ablate) or 'none'}, memo {args.memo_entries}; "
          f"RSS at start {start_mb:.1f} MB", flush=True)
    done, seed, cpu = 0, 0, time.process_time()
    window = cpu
    while done < args.decisions:
        chain = first if seed == 0 or args.same_chain else parse_chain(scene("busy", args.objects, args.chain,
                                                                                 seed=seed))
        table = SymbolTable.of(chain)
        for k in range(min(args.chain, args.decisions - done)):
            if args.facts_only:
                facts_alone(decision_facts(chain, k, table, confidence="confidence" not in options.ablate))
            else:
                reasoner.decide_event(chain, k, options, table)
            done += 1
            if done % args.every == 0:
                now = time.process_time()
                rss = rss_mb()
                print(f"{done:>7} decisions: RSS {rss:.1f} MB ({rss - start_mb:+.1f}), kept after malloc_trim "
                      f"{trimmed_resident_mb() - start_mb:+.1f}, {args.every / (now - window):.1f} decisions per "
                      f"CPU second", flush=True)
                window = time.process_time()
        seed += 1
    growth = trimmed_resident_mb() - start_mb
    scaled = growth * 100_000 / args.decisions
    verdict = ("meets" if growth <= TARGET_MB else "MISSES") if done >= 100_000 else (
        f"not shown by {done}; {scaled:+.1f} MB if it went on linearly")
    print(f"growth over {done} decisions: {growth:+.1f} MB [target <= {TARGET_MB:g} MB over 100,000: {verdict}]"
          + f"; {done / (time.process_time() - cpu):.1f} decisions per CPU second")


if __name__ == "__main__":
    main()
