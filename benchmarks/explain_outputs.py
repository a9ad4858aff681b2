"""Every explained decision of a fixed set of scenes, as JSON lines, to compare two versions exactly.

    python benchmarks/explain_outputs.py OUT.jsonl [--compare OTHER.jsonl]

The cases: the kb.testing.scenes families at N = 10 and 40 (H = 3, greedy), at N = 4 (hands 7) in
joint mode (H = 2), at N = 10 with H = 1 and (busy) H = 0, two more busy seeds, and the four
ablations on busy N = 10: every event of each, explained, memo off. With ``--compare`` the run's
lines are checked against a file another version wrote (say, main's, run from a copy of it): the
number of decisions that differ and where. A change meant to leave explanations as they are (a
cheaper rewriting, say) must print 0.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.schema import SymbolTable
from kb.testing.scenes import FAMILIES, scene


def cases() -> Iterator[tuple[list[Any], dict[str, Any], Options]]:
    for family in FAMILIES:
        for n in (10, 40):
            yield [family, n, 3, "greedy"], scene(family, n), Options(horizon=3, explain=True)
    for family in FAMILIES:
        n = 7 if family == "hands" else 4  # hands needs 2 * 3 + 1 objects
        yield [family, n, 2, "joint"], scene(family, n), Options(horizon=2, rollout="joint", explain=True)
    for family in FAMILIES:
        yield [family, 10, 1, "greedy"], scene(family, 10), Options(horizon=1, explain=True)
    yield ["busy", 10, 0, "greedy"], scene("busy", 10), Options(horizon=0, explain=True)
    for seed in (1, 2):
        yield ["busy-seed", seed], scene("busy", 10, seed=seed), Options(horizon=3, explain=True)
    for ablation in ("confidence", "affordance", "roles", "primitives"):
        yield ["ablate", ablation], scene("busy", 10), Options(horizon=3, explain=True, ablate=frozenset({ablation}))


def differences(a: Any, b: Any, path: str = "") -> list[str]:
    """Where two JSON values differ (paths)."""
    if type(a) is not type(b):
        return [path or "/"]
    if isinstance(a, dict):
        return [p for key in sorted(a.keys() | b.keys()) for p in
                ([f"{path}/{key}"] if key not in a or key not in b else differences(a[key], b[key], f"{path}/{key}"))]
    if isinstance(a, list):
        if len(a) != len(b):
            return [f"{path}[{len(a)} vs {len(b)} items]"]
        return [p for i, (x, y) in enumerate(zip(a, b, strict=True)) for p in differences(x, y, f"{path}[{i}]")]
    return [] if a == b else [path or "/"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out", type=Path)
    p.add_argument("--compare", type=Path, help="the lines another version wrote")
    args = p.parse_args()
    reasoner = Reasoner(KnowledgeBase.load("kitchen"), memo_entries=0)
    lines = []
    for case, document, options in cases():
        chain = parse_chain(document)
        table = SymbolTable.of(chain)
        for k in range(len(chain.events)):
            decision = reasoner.decide_event(chain, k, options, table)
            lines.append({"case": [*case, k], "decision": decision.model_dump(mode="json")})
    args.out.write_text("".join(json.dumps(line, sort_keys=True) + "\n" for line in lines))
    print(f"{len(lines)} explained decisions written to {args.out}")
    if args.compare:
        other = [json.loads(line) for line in args.compare.read_text().splitlines()]
        if [o["case"] for o in other] != [line["case"] for line in lines]:
            sys.exit(f"{args.compare} holds other cases; compare files of the same script")
        differ = [(line["case"], differences(o["decision"], line["decision"])) for o, line in zip(other, lines,
                                                                                                   strict=True)]
        differ = [(case, where) for case, where in differ if where]
        for case, where in differ:
            print(f"  {case}: {', '.join(where[:6])}")
        print(f"{len(differ)} of {len(lines)} decisions differ from {args.compare}")


if __name__ == "__main__":
    main()
