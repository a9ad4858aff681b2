"""Deciding with draft rules: a knowledge base made of the installed files with some replaced or
added, used for one request and never installed (the rule editor's "decide with these rules").

Runs inside a worker (plain data in and out). A draft is identified by the digest of its files'
text; the last few drafts a worker compiled are kept, so deciding several events of one input
with the same draft compiles it once.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb import KnowledgeBase, Reasoner
from kb.decision import to_json
from kb.errors import Diagnostic, RuleError, SolveError, SolveTimeout
from kb.knowledge import domain_files, learned_files
from kb.lint import check_files
from service.workers import options_of, task

#: drafts kept compiled per worker (each holds a compiled KB: a few MB)
KEPT = 2


def draft_files(root: Path, domain: str, files: dict[str, str], folder: Path) -> tuple[list[Path], dict[str, str]]:
    """The draft's file list in load order, written under ``folder``; and each written path's name
    as the client gave it (for diagnostics).

    A key naming an installed file relative to the KB root (``rules/decide.lp``,
    ``domains/kitchen/priors.lp``) replaces that file in place; a bare name (``mine.lp``) is added
    after the domain's files."""
    installed = domain_files(domain, root)
    by_key = {str(p.relative_to(root)): p for p in installed}
    unknown = sorted(k for k in files if "/" in k and k not in by_key)
    if unknown:  # answered 422 (the app's ValueError handler)
        raise ValueError(f"{', '.join(unknown)}: no such installed file of the core or domain {domain!r} "
                         f"(a new file has a bare name, e.g. mine.lp)")
    names: dict[str, str] = {}
    order: list[Path] = []
    for path in installed:
        key = str(path.relative_to(root))
        if key in files:
            path = folder / key.replace("/", "__")
            path.write_text(files[key])
            names[str(path)] = key
        order.append(path)
    for key in sorted(set(files) - set(by_key)):
        path = folder / f"added__{key}"
        path.write_text(files[key])
        names[str(path)] = key
        order.append(path)
    return order, names


def check_draft(root: Path, domain: str, files: dict[str, str]) -> list[Diagnostic]:
    """Every finding (errors and warnings) for the draft's whole file list, named as the client
    named the files."""
    with tempfile.TemporaryDirectory(prefix="esec-lam-draft-") as tmp:
        order, names = draft_files(root, domain, files, Path(tmp))
        findings = check_files(order)
        if not any(d.severity == "error" for d in findings):
            try:
                KnowledgeBase.from_files(domain, order, learned_files(domain, root)).compiled  # noqa: B018
            except RuleError as exc:
                findings = exc.diagnostics
            except RuntimeError as exc:  # clingo refused the program as a whole (e.g. a constant defined twice)
                findings = [Diagnostic(str(order[-1]), 0, 0, f"clingo: {exc}")]
        return _renamed(RuleError(findings), names, root).diagnostics


def _renamed(exc: RuleError, names: dict[str, str], root: Path) -> RuleError:
    def name(file: str) -> str:
        if file in names:
            return names[file]
        try:
            return str(Path(file).relative_to(root))
        except ValueError:
            return Path(file).name
    def message(text: str) -> str:  # clingo's notes cite other files by their written paths
        for path, key in names.items():
            text = text.replace(path, key)
        return text.replace(str(root) + "/", "")
    return RuleError([Diagnostic(name(d.file), d.line, d.column, message(d.message), d.severity)
                      for d in exc.diagnostics])


@dataclass
class _Draft:
    reasoner: Reasoner
    folder: Path
    names: dict[str, str]  # written path -> the client's name for it


_DRAFTS: OrderedDict[str, _Draft] = OrderedDict()


def _draft(root: Path, domain: str, files: dict[str, str]) -> _Draft:
    digest = hashlib.sha256(json.dumps([str(root), domain, sorted(files.items())]).encode()).hexdigest()
    if digest in _DRAFTS:
        _DRAFTS.move_to_end(digest)
        return _DRAFTS[digest]
    # the files stay on disk while the draft is kept: explanations quote rule text from them
    folder = Path(tempfile.mkdtemp(prefix="esec-lam-draft-"))
    order, names = draft_files(root, domain, files, folder)
    try:
        kb = KnowledgeBase.from_files(domain, order, learned_files(domain, root))
        kb.compiled  # noqa: B018 -- checks and compiles now, so a broken draft fails here
    except RuleError as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise _renamed(exc, names, root) from None
    except RuntimeError as exc:  # clingo refused the program as a whole (e.g. a constant defined twice)
        shutil.rmtree(folder, ignore_errors=True)
        raise _renamed(RuleError([Diagnostic(str(order[-1]), 0, 0, f"clingo: {exc}")]), names, root) from None
    _DRAFTS[digest] = draft = _Draft(Reasoner(kb), folder, names)
    while len(_DRAFTS) > KEPT:
        shutil.rmtree(_DRAFTS.popitem(last=False)[1].folder, ignore_errors=True)
    return draft


@task
def decide_with_draft(root: str, domain: str | None, files: dict[str, str], document: dict[str, Any],
                      options: dict[str, Any]) -> str:
    """The CONTRACT section 3 response (its JSON text) for ``document`` under the draft rules
    (``chain`` added for detections, as /v1/infer does)."""
    from service.pipeline import read_document
    source = read_document(document, "request", domain=domain)
    draft = _draft(Path(root), source.chain.domain, files)
    try:
        decision = draft.reasoner.decide(source.chain, options_of(options))
    except SolveTimeout:
        raise
    except SolveError as exc:  # e.g. no answer set: the draft's rules are at fault, not the server (422)
        raise RuleError([Diagnostic(", ".join(sorted(files)), 0, 0, f"with these draft rules {exc}")]) from None
    if source.perceived:
        decision = decision.model_copy(update={"chain": source.document})
    # proof nodes cite the written copies: name them as the client did
    text = to_json(decision)
    for path, key in draft.names.items():
        text = text.replace(json.dumps(path)[1:-1], f"draft:{key}")
    return text
