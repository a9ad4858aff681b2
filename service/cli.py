"""The ``esec-lam`` command line (CONTRACT section 4): the pipeline without HTTP.

    esec-lam infer [FILE] [--domain D] [--horizon H] [--rollout greedy|joint] [--top-k K] [--json]
    esec-lam kb check [DIR]
    esec-lam kb facts FILE [--event K]
    esec-lam kb priors [--data DIR]

Errors are printed as one line per problem on standard error, exit status 2 for
bad input and 1 for failures of the knowledge base or the solver.
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib import resources
from pathlib import Path
from typing import Any

from kb import ChainError, EsecError, KnowledgeBase, Options, Reasoner, parse_chain
from kb.errors import Problem, RuleError
from kb.facts import decision_facts
from kb.knowledge import DEFAULT_ROOT, available_domains, domain_files
from kb.priors import write_generated
from kb.proof import tree_size as proof_size
from kb.schema import SymbolTable

EXAMPLE = "pick_and_place.json"


def _read_document(path: str | None) -> tuple[Any, str]:
    if path is None:
        text = resources.files("kb").joinpath("examples", EXAMPLE).read_text()
        return json.loads(text), f"(bundled example {EXAMPLE})"
    file = Path(path)
    if file.suffix.lower() in (".mp4", ".avi", ".webm", ".mkv"):
        raise ChainError([Problem("FILE", "video input needs the perception pipeline, which is not built yet")])
    try:
        document = json.loads(file.read_text())
    except FileNotFoundError as exc:
        raise ChainError([Problem("FILE", f"{path}: no such file")]) from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ChainError([Problem("FILE", f"{path} is not JSON: {exc}")]) from exc
    if isinstance(document, dict) and document.get("format") == "detections/1":
        raise ChainError([Problem("format",
                                  "detections/1 input needs the perception pipeline, which is not built yet")])
    return document, path


def _load_chain(path: str | None, domain: str | None):
    document, name = _read_document(path)
    if domain is not None and isinstance(document, dict):
        document = {**document, "domain": domain}
    return parse_chain(document), name


def _instance(d: dict[str, Any]) -> str:
    return f"{d['primitive']}({', '.join(d['args'])})" if d["args"] else d["primitive"]


def _relation(e: dict[str, Any]) -> str:
    text = f"{e['type']}({e['subject']}, {e['object']}) = {e['value']}"
    return text + (f" ({e['confidence']:.2f})" if "confidence" in e else "")


def render(decision: dict[str, Any], source: str) -> str:
    cur, nxt = decision["current"], decision["next"]
    lines = [f"{source}: domain {decision['domain']}, {len(decision['per_event'])} events",
             f"current  (k={cur['k']}): {_instance(cur)}  score {cur['score']:.2f}"]
    lines += [f"           because {'before' if e['phase'] == 'pre' else 'now'}: {_relation(e)}"
              for e in cur.get("evidence", [])]
    lines.append(f"next             : {_instance(nxt)}  score {nxt['score']:.2f}")
    lines += [f"           because {_relation(e)}" for e in nxt.get("evidence", [])]
    if decision["alternatives"]:
        lines.append("alternatives     : " + ", ".join(f"{_instance(a)} {a['score']:.2f}"
                                                    for a in decision["alternatives"]))
    for step in decision["rollout"]:
        effects = "; ".join(_relation(e) for e in step["effects"]) or "no change"
        lines.append(f"rollout step {step['step']}   : {_instance(step)}  score {step['score']:.2f}  -> {effects}")
    lines.append("segments         : " + "  ".join(
        f"[{s['from_k']}..{s['to_k']}] {_instance(s)}" for s in decision["segments"]))
    if "explanation" in decision:
        lines += ["", "explanation      : " + decision["explanation"]["text"]]
        proof = decision["explanation"]["proof"]
        if proof is not None:
            lines.append(f"proof of current : {proof_size(proof)} nodes, from {proof['rule']}"
                         " (--json prints the tree)")
    return "\n".join(lines)


def cmd_infer(args: argparse.Namespace) -> int:
    chain, source = _load_chain(args.file, args.domain)
    options = Options(horizon=args.horizon, rollout=args.rollout, top_k=args.top_k, explain=args.explain)
    decision = Reasoner(KnowledgeBase.load(chain.domain, Path(args.kb))).decide(chain, options)
    print(json.dumps(decision, indent=2) if args.json else render(decision, source))
    return 0


def cmd_kb_check(args: argparse.Namespace) -> int:
    root = Path(args.dir) if args.dir else DEFAULT_ROOT
    if (root / "rules").is_dir():
        targets = {d: domain_files(d, root) for d in available_domains(root)}
    else:  # a folder of .lp files: check it as a domain overlay on the core rules
        targets = {root.name: sorted((DEFAULT_ROOT / "rules").glob("*.lp")) + sorted(root.glob("*.lp"))}
    status = 0
    seen: set[str] = set()
    for domain, files in targets.items():
        try:
            findings = list(KnowledgeBase.from_files(domain, files).warnings)
        except RuleError as exc:
            findings = exc.diagnostics
        for d in findings:
            if str(d) not in seen:
                seen.add(str(d))
                print(d, file=sys.stderr)
        errors = sum(d.severity == "error" for d in findings)
        status |= bool(errors)
        print(f"{domain}: {len(files)} files, {errors} errors, {len(findings) - errors} warnings")
    return status


def cmd_kb_facts(args: argparse.Namespace) -> int:
    chain, source = _load_chain(args.file, None)
    k = len(chain.events) - 1 if args.event is None else args.event
    if not 0 <= k < len(chain.events):
        raise ChainError([Problem("--event", f"k={k} is not an event of the chain (0..{len(chain.events) - 1})")])
    table = SymbolTable.of(chain)
    print(f"% esec-lam facts for event k={k} of {source} (domain {chain.domain})")
    print(f"% python -m clingo kb/rules/*.lp kb/domains/{chain.domain}/*.lp THIS_FILE")
    print(decision_facts(chain, k, table), end="")
    return 0


def cmd_kb_priors(args: argparse.Namespace) -> int:
    for path in write_generated(Path(args.data), Path(args.kb)):
        print(f"wrote {path}")
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="esec-lam", description="eSEC-LAM: manipulation understanding over event chains")
    p.add_argument("--kb", default=str(DEFAULT_ROOT), help="knowledge base root (rules/ and domains/)")
    sub = p.add_subparsers(dest="command", required=True)

    infer = sub.add_parser("infer", help="decide current, next and the rollout for an event chain")
    infer.add_argument("file", nargs="?", help="esec/1 JSON (default: the bundled example)")
    infer.add_argument("--domain", help="override the document's domain")
    infer.add_argument("--horizon", type=int, default=3)
    infer.add_argument("--rollout", choices=["greedy", "joint"], default="greedy")
    infer.add_argument("--top-k", type=int, default=3)
    infer.add_argument("--json", action="store_true", help="print the CONTRACT section 3 response only")
    infer.add_argument("--explain", action=argparse.BooleanOptionalAction, default=True,
                       help="add the explanation: proof trees, saliency trace, text (default: on)")
    infer.set_defaults(run=cmd_infer)

    kb = sub.add_parser("kb", help="knowledge base tools").add_subparsers(dest="kb_command", required=True)
    check = kb.add_parser("check", help="parse and validate .lp rule files")
    check.add_argument("dir", nargs="?", help="a knowledge base root, or a folder of .lp files (a domain)")
    check.set_defaults(run=cmd_kb_check)
    facts = kb.add_parser("facts", help="write the ASP facts of an event chain's decision")
    facts.add_argument("file")
    facts.add_argument("--event", type=int, help="event k (default: the last)")
    facts.set_defaults(run=cmd_kb_facts)
    priors = kb.add_parser("priors", help="regenerate the data-derived rule files")
    priors.add_argument("--data", default="../shared/data")
    priors.set_defaults(run=cmd_kb_priors)
    return p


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
    except (EsecError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
