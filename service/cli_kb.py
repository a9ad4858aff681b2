"""The ``esec-lam kb`` commands: check rule files, write a decision's facts, regenerate the priors,
learn a library (service.cli registers them with ``add_kb_commands``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kb import ChainError, KnowledgeBase
from kb.errors import Problem, RuleError
from kb.facts import decision_facts
from kb.knowledge import DEFAULT_ROOT, available_domains, domain_files, learned_files
from kb.priors import write_generated
from kb.schema import SymbolTable
from service.cli_support import add_perception_arguments, kb_root, load_input


def cmd_kb_learn(args: argparse.Namespace) -> int:
    from kb.learn import learn_files

    if args.metaworld:  # the evaluation is a separate layer, imported on use
        from evaluation.labelled import learn_tabletop

        result = learn_tabletop(args.output, args.report, **({"paths": tuple(args.paths)} if args.paths else {}),
                                **({"prior": args.prior} if args.prior is not None else {}))
    else:
        if not args.chains or not args.domain or not args.output:
            raise ChainError([Problem("kb learn", "give CHAIN.json files, --domain and -o (or --metaworld)")])
        domain_files(args.domain, kb_root(args))
        result = learn_files([Path(c) for c in args.chains], args.domain, Path(args.output),
                             Path(args.report) if args.report else None, kb_root(args),
                             command="esec-lam kb learn " + " ".join(Path(c).name for c in args.chains),
                             context=args.context, prior=args.prior)
    for item in result.learned:
        print(f"{item.primitive}: {item.examples} examples, {len(item.conditions)} conditions, "
              f"threshold {item.threshold / 1000:.2f}" + ("  (thin data)" if item.thin else ""), file=sys.stderr)
    print(f"learned {len(result.learned)} primitives in {result.seconds:.1f} s", file=sys.stderr)
    return 0


def cmd_kb_check(args: argparse.Namespace) -> int:
    root = Path(args.dir) if args.dir else DEFAULT_ROOT
    core = sorted((DEFAULT_ROOT / "rules").glob("*.lp"))
    learned: dict[str, list[Path]] = {}  # a root's domains: their learned libraries, each checked on top
    if (root / "rules").is_dir():
        targets = {d: domain_files(d, root) for d in available_domains(root)}
        learned = {d: learned_files(d, root) for d in targets}
    elif root.is_file() and root.suffix == ".lp":  # one rule file: an overlay on the core rules
        targets = {root.stem: [*core, root]}
    elif root.is_dir() and list(root.glob("*.lp")):  # a folder of .lp files: a domain overlay on the core rules
        targets = {root.name: core + sorted(root.glob("*.lp"))}
    else:
        print(f"esec-lam: {root}: not a knowledge base root (rules/ and domains/), a folder of .lp files or an "
              f".lp file", file=sys.stderr)
        return 2
    status = 0
    seen: set[str] = set()
    for domain, files in targets.items():
        try:
            kb = KnowledgeBase.from_files(domain, files, learned.get(domain, ()))
            findings = [*kb.warnings, *(d for variant in kb.learned_libraries for d in variant.warnings)]
        except RuleError as exc:
            findings = exc.diagnostics
        for d in findings:
            if str(d) not in seen:
                seen.add(str(d))
                print(d, file=sys.stderr)
        errors = sum(d.severity == "error" for d in findings)
        status = 2 if errors else status  # the files checked are the input: rejected like any input
        extra = f" and {len(learned[domain])} learned" if learned.get(domain) else ""
        print(f"{domain}: {len(files)} files{extra}, {errors} errors, {len(findings) - errors} warnings")
    return status


def cmd_kb_facts(args: argparse.Namespace) -> int:
    loaded = load_input(args)
    chain, source = loaded.chain, loaded.name
    k = len(chain.events) - 1 if args.event is None else args.event
    if not 0 <= k < len(chain.events):
        raise ChainError([Problem("--event", f"k={k} is not an event of the chain (0..{len(chain.events) - 1})")])
    table = SymbolTable.of(chain)
    print(f"% esec-lam facts for event k={k} of {source} (domain {chain.domain})")
    print(f"% python -m clingo kb/rules/*.lp kb/domains/{chain.domain}/*.lp THIS_FILE")
    print(decision_facts(chain, k, table), end="")
    return 0


def cmd_kb_priors(args: argparse.Namespace) -> int:
    for path in write_generated(Path(args.data), kb_root(args)):
        print(f"wrote {path}")
    return 0


def add_kb_commands(sub: argparse._SubParsersAction) -> None:
    """The ``kb`` command and its sub-commands, under the top-level parser's ``sub``."""
    kb = sub.add_parser("kb", help="knowledge base tools").add_subparsers(dest="kb_command", required=True)
    check = kb.add_parser("check", help="parse and validate .lp rule files")
    check.add_argument("dir", nargs="?", help="a knowledge base root, a folder of .lp files (a domain) or one "
                                              ".lp file (default: the bundled rules)")
    check.set_defaults(run=cmd_kb_check)
    facts = kb.add_parser("facts", help="write the ASP facts of an event chain's decision")
    facts.add_argument("file")
    add_perception_arguments(facts)
    facts.add_argument("--event", type=int, help="event k (default: the last)")
    facts.set_defaults(run=cmd_kb_facts)
    priors = kb.add_parser("priors", help="regenerate the data-derived rule files")
    priors.add_argument("--data", default="../shared/data")
    learn = kb.add_parser("learn", help="learn a primitive library from labelled esec/1 chains")
    learn.add_argument("chains", nargs="*", help="labelled esec/1 chains (CONTRACT section 5)")
    learn.add_argument("--domain", help="the domain whose library is learned (the chains' domain)")
    learn.add_argument("-o", "--output", help="the .lp file to write (checked first; never half-written)")
    learn.add_argument("--report", help="also write a Markdown report here")
    learn.add_argument("--context", action="store_true",
                       help="learn two-argument primitives with a third, context slot: the scene's support "
                            "(on with --metaworld; README, 'Learning the library')")
    learn.add_argument("--prior", type=float, metavar="S",
                       help="pull the learned weights toward the domain's hand-written definitions with strength S "
                            "(0: none; default kb.learn.model.PRIOR; README, 'The expert prior')")
    learn.add_argument("--metaworld", action="store_true",
                       help="learn the tabletop library from the Meta-World train seeds (the `sim` extra); "
                            "-o defaults to kb/domains/tabletop/learned/metaworld.lp, the library the tabletop domain "
                            "decides gripper chains with")
    learn.add_argument("--paths", nargs="+", choices=("truth", "masks", "rgbd"),
                       help="with --metaworld: the paths whose chains are pooled (default truth masks; for an "
                            "RGB-D camera's library: truth rgbd)")
    learn.set_defaults(run=cmd_kb_learn)
    priors.set_defaults(run=cmd_kb_priors)
