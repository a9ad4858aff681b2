"""``esec-lam batch``: the arguments and the run (the CLI adds the subcommand with these).

    esec-lam batch INPUT... --out results.jsonl [--address HOST:PORT] [--workers N] [--resume]
                   [--domain D] [--horizon H] [--rules X.lp] [--table segments.parquet]

Exit status: 0 when every input was answered, 1 when some input failed (its line says why) or the
knowledge base cannot be loaded, 2 for a bad command (nothing to answer, an output that exists
without --resume, a malformed manifest), 130 when interrupted (the output holds what was answered;
--resume goes on from there).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from kb import Options
from kb.errors import ChainError, Problem
from kb.knowledge import domain_files
from kb.vocabulary import DEFAULT_DOMAIN
from service.batch.inputs import discover
from service.batch.results import Results, write_table
from service.batch.runner import DEFAULT_RETRIES, Counts, Progress, Runtime, run
from service.batch.work import Settings, load_kb
from service.pipeline import PerceptionOptions


def _count(least: int):
    def parse(text: str) -> int:
        value = int(text)
        if value < least:
            raise argparse.ArgumentTypeError(f"must be at least {least}, got {value}")
        return value
    return parse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="recordings (videos, detections or esec/1 JSON), folders searched for them, globs, "
                        "or manifests (.txt one path a line; .csv with a path and an optional domain column)")
    p.add_argument("--out", type=Path, required=True, help="the JSON Lines results, one line per input")
    p.add_argument("--address", help="a Ray cluster HOST:PORT (default: a Ray runtime started on this machine)")
    p.add_argument("--workers", type=_count(1),
                   help="worker processes (default: one per core; on a cluster: its CPUs)")
    p.add_argument("--resume", action="store_true", help="answer only the inputs --out does not answer yet")
    p.add_argument("--retries", type=_count(0), default=DEFAULT_RETRIES,
                   help=f"runs of an input again after its worker died (default {DEFAULT_RETRIES})")
    p.add_argument("--table", type=Path, help="also write one row per segment as Parquet (needs pyarrow)")
    p.add_argument("--domain", help="override every document's domain (a CSV manifest's column overrides this)")
    p.add_argument("--rules", type=Path, action="append", default=[], metavar="X.lp",
                   help="extra rule file loaded after the domain's (repeatable)")
    p.add_argument("--horizon", type=int, default=3)
    p.add_argument("--rollout", choices=["greedy", "joint"], default="greedy")
    p.add_argument("--top-k", type=int, default=3)
    p.add_argument("--explain", action=argparse.BooleanOptionalAction, default=True,
                   help="add the explanation to each response (default: on, as infer)")


def _settings(args: argparse.Namespace, perception: PerceptionOptions, root: Path) -> Settings:
    options = Options(horizon=args.horizon, rollout=args.rollout, top_k=args.top_k, explain=args.explain)
    if args.domain is not None:
        domain_files(args.domain, root)  # an unknown name fails at once, not once per input
    for rule in args.rules:
        if not rule.is_file():
            raise ChainError([Problem("--rules", f"{rule}: no such file")])
    rules = tuple(r.absolute() for r in args.rules)
    if rules:  # checked here once: a rule error is the command's, not every input's
        load_kb(args.domain or DEFAULT_DOMAIN, root, rules)
    if perception.profile is not None:
        perception = replace(perception, profile=perception.profile.absolute())
    return Settings(options, perception, root.absolute(), rules)


def run_batch(args: argparse.Namespace, perception: PerceptionOptions, root: Path) -> int:
    settings = _settings(args, perception, root)
    found = discover(args.inputs, args.domain)
    if not found.jobs:
        raise ChainError([Problem("INPUT", f"no recordings in {' '.join(args.inputs)}")])
    counts, interrupted = Counts(), False
    with Results.open(args.out, args.resume) as results:
        todo = [job for job in found.jobs if job.key not in results.answered]
        notes = [f"{found.duplicates} reached twice"] if found.duplicates else []
        if args.resume:
            notes.append(f"{len(found.jobs) - len(todo)} already in {args.out}")
        if results.dropped:
            notes.append(f"{results.dropped} lines of lost workers or cut short answered again")
        listed = f" ({', '.join(notes)})" if notes else ""
        print(f"batch: {len(found.jobs)} inputs{listed}, {len(todo)} to answer", file=sys.stderr)
        if todo:
            progress = None
            try:
                with Runtime(args.address, args.workers) as runtime:
                    where = f"cluster {args.address}" if args.address else "local Ray runtime"
                    print(f"batch: {where}, {runtime.cpus} CPUs, started in {runtime.started_s:.1f} s",
                          file=sys.stderr)
                    progress = Progress(len(todo))
                    run(todo, settings, results, runtime, args.retries, progress, counts)
            except KeyboardInterrupt:
                interrupted = True
            finally:
                if progress is not None:
                    progress.close()
    print(f"batch: {counts.done} answered ({counts.ok} ok, {counts.failed} failed) in {counts.seconds:.1f} s, "
          f"{counts.rate:.2f} inputs/s -> {args.out}", file=sys.stderr)
    if args.table is not None:
        rows = write_table(args.out, args.table)
        print(f"batch: {rows} segments -> {args.table}", file=sys.stderr)
    if interrupted:
        print(f"batch: interrupted; --resume answers the {len(todo) - counts.done} inputs left", file=sys.stderr)
        return 130
    return 1 if counts.failed else 0
