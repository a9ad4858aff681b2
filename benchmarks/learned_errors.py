"""Error analysis of the learned tabletop library, leave-one-seed-out on the train seeds.

    python benchmarks/learned_errors.py [--path truth] [--learn-paths truth,masks] [--balance B]
                                        [--sample 12] [--json errors.json] [--test-seeds 10 11 12]

Learns on all train seeds but one (evaluation.labelled.TRAIN_SEEDS; truth and masks chains pooled,
as `kb learn --metaworld`; ``--learn-paths`` another pool, e.g. truth,rgbd for the rgbd path's
library), decides the held-out seed's chains of ``--path`` with the real reasoner, every seed in
turn, and prints: the confusion of label vs decision (pooled over the folds and per task), and for a
sample of wrong events the labelled and decided instances, the reasoner's scores of both (its ranked
alternatives; None where the labelled instance was not feasible) and the model's own score of the
labelled instance (w . f - theta, which is also defined where it is not feasible), with the
relations of the event's states. ``--test-seeds``: learned on every train seed, these decided
instead (the validation seeds, 10-12; the evaluation's test seeds 2-6 only to report, once).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.learned_library import chains, leave_one_seed_out
from evaluation.classical import ClassicalESEC
from evaluation.labelled import LEARN_CONTEXT, LEARN_L1, LEARN_THETA_MIN, TRAIN_SEEDS
from evaluation.scoring import classical_top1
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import domain_files
from kb.learn import model
from kb.learn.examples import collect
from kb.learn.induce import Learned
from kb.learn.library import CHANGES, label_arities, learn
from kb.reasoner import MAX_TOP_K
from kb.schema import EventChain
from kb.vocabulary import IDLE

DOMAIN = "tabletop"


def model_scores(kb: KnowledgeBase, learned: tuple[Learned, ...],
                 chain: EventChain) -> dict[tuple[int, str, tuple[str, ...]], float]:
    """The model's own score w . f - theta of every instance of every learned primitive at every event."""
    library = kb.library
    roles = library.category_roles
    manipulators = frozenset(c for c, r in roles.items() if "manipulator" in r)
    supports = frozenset(c for c, r in roles.items() if "support" in r)
    arities = {item.primitive: len(item.slots) for item in learned}
    widened = frozenset(p for p in arities if arities[p] == 3 and LEARN_CONTEXT)
    out = {}
    for arity in sorted(set(arities.values())):
        ex = collect([chain], arity, manipulators, {**label_arities([chain], library), **arities}, CHANGES, widened,
                     supports, fixtures=library.fixtures)
        index = {c: n for n, c in enumerate(ex.conditions)}
        for item in learned:
            if len(item.slots) != arity:
                continue
            w = np.zeros(len(ex.conditions))
            for cond, weight, _, _ in item.conditions:
                w[index[cond]] = weight / 1000
            scores = ex.features @ w - item.threshold / 500
            for n, (k, args) in enumerate(zip(ex.k, ex.args)):
                out[(int(k), item.primitive, args)] = float(scores[n])
    return out


def label_of(chain: EventChain, k: int) -> str | None:
    label = chain.events[k].label if 0 <= k < len(chain.events) else None
    return label.primitive if label is not None else None


def relations(chain: EventChain, k: int, objects: set[str]) -> list[str]:
    return [f"{r.type}({r.subject},{r.object})={r.value}@{r.confidence:.2f}" for r in chain.events[k].relations
            if r.value != "UNK" and {r.subject, r.object} <= objects]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--path", default="truth")
    parser.add_argument("--noise", default="clean")
    parser.add_argument("--sample", type=int, default=12)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--learn-paths", default="truth,masks", help="the paths whose train chains it learns from")
    parser.add_argument("--test-seeds", type=int, nargs="*", default=[],
                        help="learn on every train seed and decide these instead")
    parser.add_argument("--balance", type=float, default=model.BALANCE, help="kb.learn.model.BALANCE")
    args = parser.parse_args()
    model.BALANCE = args.balance
    base = domain_files(DOMAIN)
    rows: list[dict[str, Any]] = []
    classical = []
    seeds = set(TRAIN_SEEDS)
    splits = [(seeds, set(args.test_seeds))] if args.test_seeds else leave_one_seed_out(seeds)
    for train_seeds, test_seeds in splits:
        fitted = ClassicalESEC().fit((t["chain"], t["labels"]) for t in chains(args.path, train_seeds))
        classical.append(100 * classical_top1(fitted, chains(args.path, test_seeds, args.noise))["top1"])
        train = [parse_chain(t["chain"]) for p in args.learn_paths.split(",") for t in chains(p, train_seeds)]
        result = learn(train, DOMAIN, base, score=False, context=LEARN_CONTEXT, l1=LEARN_L1, theta_min=LEARN_THETA_MIN)
        out = Path(tempfile.mkdtemp(prefix="esec-errors-")) / "learned.lp"
        out.write_text(result.text)
        kb = KnowledgeBase.from_files(DOMAIN, [*base, out])
        reasoner, options = Reasoner(kb), Options(horizon=1, top_k=MAX_TOP_K, time_limit=60.0)
        for t in chains(args.path, test_seeds, args.noise):
            chain = parse_chain(t["chain"])
            own = model_scores(kb, result.learned, chain)
            for k in range(1, len(chain.events)):
                label = chain.events[k].label
                if label is None:
                    continue
                d = reasoner.decide_event(chain, k, options)
                ranked = [(c.primitive, tuple(c.args), c.score) for c in [d.current, *d.alternatives]]
                gold_args = tuple(label.args or ())
                gold_model = max((s for (kk, p, a), s in own.items() if kk == k and p == label.primitive
                                  and a[:len(gold_args)] == gold_args), default=None)
                gold_rank = next((n for n, c in enumerate(ranked) if c[0] == label.primitive), None)
                objects = {*gold_args, *d.current.args}
                rows.append({"task": t["task"], "seed": t["seed"], "k": k, "frame": chain.events[k].frame,
                             "label": label.primitive, "label_args": list(gold_args),
                             "current": d.current.primitive, "current_args": list(d.current.args),
                             "current_score": d.current.score, "gold_rank": gold_rank,
                             "gold_score": ranked[gold_rank][2] if gold_rank is not None else None,
                             "gold_model": gold_model,
                             "current_model": own.get((k, d.current.primitive, tuple(d.current.args))),
                             "prev_label": label_of(chain, k - 1), "next_label": label_of(chain, k + 1),
                             "before": relations(chain, k - 1, objects), "after": relations(chain, k, objects),
                             "alternatives": [f"{p}({','.join(a)}) {s:.3f}" for p, a, s in ranked[:6]]})
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    hits = sum(r["label"] == r["current"] for r in rows)
    print(f"{args.path} {args.noise}: {hits}/{len(rows)} = {100 * hits / len(rows):.1f} %; classical eSEC "
          f"{' / '.join(f'{c:.1f}' for c in classical)} (per split: {' / '.join(str(sorted(s[1])) for s in splits)})")
    confusion = Counter((r["label"], r["current"]) for r in rows if r["label"] != r["current"])
    print("label -> decided (wrong events):")
    for (a, b), n in confusion.most_common():
        print(f"  {a:9s} -> {b:9s} {n}")
    per_task = Counter(r["task"] for r in rows if r["label"] != r["current"])
    print("wrong per task:", dict(per_task.most_common()))
    boundary = sum(r["label"] != r["current"] and r["current"] in (r["prev_label"], r["next_label"]) for r in rows)
    print(f"wrong events decided as the label before or after them: {boundary}")
    infeasible = sum(r["label"] != r["current"] and r["gold_rank"] is None for r in rows)
    print(f"wrong events whose label is not among the ranked candidates: {infeasible}; idle decided: "
          f"{sum(r['current'] == IDLE and r['label'] != IDLE for r in rows)}")
    wrong = [r for r in rows if r["label"] != r["current"]]
    for r in wrong[:: max(1, len(wrong) // max(1, args.sample))][:args.sample]:
        print(f"\n{r['task']} s{r['seed']} k={r['k']} frame {r['frame']}: label {r['label']}{tuple(r['label_args'])} "
              f"(prev {r['prev_label']}, next {r['next_label']}) decided {r['current']}{tuple(r['current_args'])}"
              f" score {r['current_score']:.3f} model {r['current_model']}; label rank {r['gold_rank']} score "
              f"{r['gold_score']} model {r['gold_model']}")
        print("  ranked:", "; ".join(r["alternatives"]))
        print("  before:", " ".join(r["before"]))
        print("  after: ", " ".join(r["after"]))


if __name__ == "__main__":
    main()
