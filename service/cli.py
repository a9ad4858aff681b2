"""The ``esec-lam`` command line (CONTRACT section 4): the pipeline without HTTP.

    esec-lam infer [FILE] [--domain D] [--horizon H] [--rollout greedy|joint] [--top-k K] [--json]
    esec-lam batch INPUT... --out results.jsonl [--address HOST:PORT] [--workers N] [--resume]
    esec-lam kb check [DIR]
    esec-lam kb facts FILE [--event K]
    esec-lam kb priors [--data DIR]
    esec-lam kb learn CHAIN.json... --domain D -o learned.lp [--report learned.md]
    esec-lam kb learn --metaworld        # the tabletop library from the Meta-World train seeds

Errors are printed as one line per problem on standard error, exit status 2 for
bad input and 1 for failures of the knowledge base or the solver.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from kb import ChainError, EsecError, KnowledgeBase, Options, Reasoner
from kb.decision import Decision, Effect, Evidence, Instance, Segment, Step, to_json
from kb.errors import Problem, RuleError, Unsatisfiable
from kb.explain.supports import tree_size as proof_size
from kb.knowledge import domain_files, learned_files
from kb.scoring import DEFAULT_SCORING, SCORINGS
from service.batch.command import add_arguments as add_batch_arguments
from service.batch.command import run_batch
from service.cli_kb import add_kb_commands
from service.cli_support import Progress, add_perception_arguments, kb_root, load_input, perception_options
from service.render import render_input


def _instance(d: Instance | Step | Segment) -> str:
    return f"{d.primitive}({', '.join(d.args)})" if d.args else d.primitive


def _relation(e: Effect | Evidence) -> str:
    text = f"{e.type}({e.subject}, {e.object}) = {e.value}"
    return text + (f" ({e.confidence:.2f})" if isinstance(e, Evidence) else "")


def render(decision: Decision, source: str) -> str:
    cur, nxt = decision.current, decision.next
    library = f" (its learned library {decision.library})" if decision.library else ""
    lines = [f"{source}: domain {decision.domain}{library}, {len(decision.per_event)} events",
             f"current  (k={cur.k}): {_instance(cur)}  score {cur.score:.2f}"]
    lines += [f"           because {'before' if e.phase == 'pre' else 'now'}: {_relation(e)}"
              for e in cur.evidence or []]
    lines.append(f"next             : {_instance(nxt)}  score {nxt.score:.2f}")
    lines += [f"           because {_relation(e)}" for e in nxt.evidence or []]
    if decision.alternatives:
        lines.append("alternatives     : " + ", ".join(f"{_instance(a)} {a.score:.2f}" for a in decision.alternatives))
    for step in decision.rollout:
        effects = "; ".join(_relation(e) for e in step.effects) or "no change"
        lines.append(f"rollout step {step.step}   : {_instance(step)}  score {step.score:.2f}  -> {effects}")
    lines.append("segments         : " + "  ".join(
        f"[{s.from_k}..{s.to_k}] {_instance(s)}" for s in decision.segments))
    if decision.explanation is not None:
        lines += ["", "explanation      : " + decision.explanation.text]
        proof = decision.explanation.proof
        if proof is not None:
            lines.append(f"proof of current : {proof_size(proof)} nodes, from {proof['rule']}"
                         " (--json prints the tree)")
    return "\n".join(lines)


def cmd_infer(args: argparse.Namespace) -> int:
    if args.domain is not None:  # before any perception: a wrong name fails at once
        domain_files(args.domain, kb_root(args))
    source = load_input(args)
    options = Options(horizon=args.horizon, rollout=args.rollout, top_k=args.top_k, explain=args.explain,
                      scoring=args.scoring)
    decision = Reasoner(_with_rules(source.chain.domain, args)).decide(source.chain, options)
    if source.perceived:
        decision = decision.model_copy(update={"chain": source.document})
    print(to_json(decision, indent=2) if args.json else render(decision, source.name))
    return 0


def _with_rules(domain: str, args: argparse.Namespace) -> KnowledgeBase:
    """The domain's knowledge base, with the ``--rules`` files on top (checked with it; their problems
    are the caller's input errors)."""
    extra = [Path(r) for r in args.rules or ()]
    missing = [Problem("--rules", f"{r}: no such file") for r in extra if not r.is_file()]
    if missing:
        raise ChainError(missing)
    if not extra:
        return KnowledgeBase.load(domain, kb_root(args))
    try:
        return KnowledgeBase.from_files(domain, [*domain_files(domain, kb_root(args)), *extra],
                                        learned_files(domain, kb_root(args)))
    except RuleError as exc:
        raise ChainError([Problem("--rules", str(d)) for d in exc.diagnostics if d.severity == "error"]) from exc


def cmd_perceive(args: argparse.Namespace) -> int:
    source = load_input(args)
    if not source.perceived:
        raise ChainError([Problem("INPUT", "already an esec/1 event chain: nothing to perceive")])
    document = source.document
    text = json.dumps(document, indent=1)
    if args.output in (None, "-"):
        print(text)
    else:
        out = Path(args.output)
        tmp = out.with_name(f".{out.name}.tmp")
        tmp.write_text(text + "\n")
        tmp.replace(out)
        print(f"{source.name}: {len(document['objects'])} objects, {len(document['events'])} events "
              f"-> {out}", file=sys.stderr)
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    written = render_input(args.file, Path(args.output), perception_options(args), args.domain, kb_root(args),
                           Path(args.matrix) if args.matrix else None, progress=Progress())
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import logging

    import uvicorn

    from service.app import create_app
    from service.settings import Settings
    from service.state import require_kb
    overrides = {k: v for k, v in (("host", args.host), ("port", args.port), ("workers", args.workers)) if v}
    if args.kb is not None:  # else ESEC_LAM_KB_DIR, else the bundled rules
        overrides["kb_dir"] = Path(args.kb)
    settings = Settings(**overrides)
    require_kb(settings.kb_root())  # before the server starts: say what the folder lacks, no traceback
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s")
    # the app logs each request itself (with its request id): uvicorn's access log would repeat it
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info", access_log=False)
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    return run_batch(args, perception_options(args), kb_root(args))


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="esec-lam", description="eSEC-LAM: manipulation understanding over event chains")
    p.add_argument("--kb", help="knowledge base root (rules/ and domains/; default: the bundled one, or "
                                "ESEC_LAM_KB_DIR for serve)")
    sub = p.add_subparsers(dest="command", required=True)

    infer = sub.add_parser("infer", help="decide current, next and the rollout for an event chain",
                           formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    infer.add_argument("file", nargs="?", help="a video, detections JSON or esec/1 JSON (default: the bundled example)")
    infer.add_argument("--domain", help="override the document's domain")
    infer.add_argument("--horizon", type=int, default=3, help="look-ahead steps of the rollout")
    infer.add_argument("--rollout", choices=["greedy", "joint"], default="greedy",
                       help="greedy: each step the best in the state before it; joint: the plan as a whole")
    infer.add_argument("--top-k", type=int, default=3, help="alternatives reported")
    infer.add_argument("--scoring", choices=SCORINGS, default=DEFAULT_SCORING,
                       help="relative: a confidence counts relative to its event's most confident relation; "
                            "paper: as observed (the paper's sigma)")
    infer.add_argument("--json", action="store_true", help="print the CONTRACT section 3 response only")
    infer.add_argument("--rules", action="append", help="a rule file added on top of the domain for this call "
                                                        "(repeatable; e.g. one written by `kb learn`)")
    infer.add_argument("--explain", action=argparse.BooleanOptionalAction, default=True,
                       help="add the explanation: proof trees, saliency trace, text")
    add_perception_arguments(infer)
    infer.set_defaults(run=cmd_infer)

    perceive = sub.add_parser("perceive", help="video or detections -> esec/1 event chain")
    perceive.add_argument("file", help="a video (mp4, avi, webm, mkv) or detections JSON")
    perceive.add_argument("-o", "--output", help="where to write the chain (default: standard output)")
    perceive.add_argument("--domain", help="the chain's domain (default: kitchen, or the detections' own)")
    add_perception_arguments(perceive)
    perceive.set_defaults(run=cmd_perceive)

    draw = sub.add_parser("render", help="draw boxes, tracks, keypoints, relations and primitives on the video")
    draw.add_argument("file", help="a video")
    draw.add_argument("-o", "--output", required=True, help="the annotated video (mp4, avi, mkv, webm)")
    draw.add_argument("--matrix", help="also write the eSEC matrix as a PNG here")
    draw.add_argument("--domain")
    add_perception_arguments(draw)
    draw.set_defaults(run=cmd_render)

    serve = sub.add_parser("serve", help="the HTTP service (settings from ESEC_LAM_* variables)")
    serve.add_argument("--host", help="default 127.0.0.1 (ESEC_LAM_HOST)")
    serve.add_argument("--port", type=int, help="default 8000 (ESEC_LAM_PORT)")
    serve.add_argument("--workers", type=int, help="worker processes (ESEC_LAM_WORKERS, default 2)")
    serve.set_defaults(run=cmd_serve)

    batch = sub.add_parser("batch", help="answer many recordings on Ray, one JSON line each (the `ray` extra)")
    add_batch_arguments(batch)
    add_perception_arguments(batch)
    batch.set_defaults(run=cmd_batch)

    add_kb_commands(sub)

    evaluate = sub.add_parser("eval", help="the paper's experiments (Meta-World needs the `sim` extra)")
    evaluate.add_argument("experiment", choices=["all", "predicates", "recognition", "next", "robustness",
                                                 "ablation", "explanation", "generalisation", "learned", "sequences"],
                          help="learned: the learned library's experiments; sequences: experiment 2 on the "
                               "annotation sequences alone (EPIC-100, Assembly101, KIT), no Meta-World")
    evaluate.add_argument("--quick", action="store_true", help="a few episodes and a sample of sequences")
    evaluate.add_argument("--test-seeds", type=int, nargs="+",
                          help="the Meta-World test seeds (default 2-6; --quick: 1)")
    evaluate.add_argument("--out", type=Path, default=Path("eval-report"), help="folder for report.md, JSON, plots")
    evaluate.add_argument("--data", type=Path, help="the shared annotation data (default: ../shared/data)")
    evaluate.add_argument("--workers", type=_positive, help="processes (default: one per core)")
    evaluate.set_defaults(run=cmd_eval)
    return p


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def cmd_eval(args: argparse.Namespace) -> int:
    # the evaluation is a separate layer, imported on use: serving never loads it
    from evaluation.report import EXPERIMENTS, LEARNED_EXPERIMENTS, run
    from evaluation.sequences import DEFAULT_DATA

    metaworld = True
    if args.experiment == "learned":  # the learned library's rows beside the hand-written (no EPIC-100 part)
        experiments, sequences = LEARNED_EXPERIMENTS, False
    elif args.experiment == "sequences":  # the real annotations alone: no simulator needed
        experiments, sequences, metaworld = ("next",), True, False
    else:
        experiments, sequences = (EXPERIMENTS if args.experiment == "all" else (args.experiment,)), True
    run(args.out, args.data or DEFAULT_DATA, quick=args.quick, workers=args.workers, experiments=experiments,
        test_seeds=tuple(args.test_seeds) if args.test_seeds else None, sequences=sequences, metaworld=metaworld)
    print((args.out / "report.md").read_text())
    print(f"written: {args.out / 'report.md'}, {args.out / 'results.json'}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:  # e.g. piped into head: the reader has what it wanted
        sys.stderr.close()
        return 0
    except ChainError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    except Unsatisfiable as exc:  # the rules chosen (a domain, --rules) reject every answer: the caller's to fix
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (EsecError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
