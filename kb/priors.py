"""The transition priors psi of the decision, learned from real annotations.

Each dataset's verbs map to short sequences of primitives (the mappings below are
the documentation: a verb that names no change of relations, such as ``look`` or
``wash``, maps to nothing and is skipped). Per video (or per take and hand) the
mapped primitives form a sequence; ``prior(P0, P, W)`` is then P(P follows P0) in
permille, add-one smoothed over the domain's primitives. The row ``idle`` is the
unigram distribution where the data has no idle state (EPIC, Assembly101) and the
observed transitions out of idle where it has (KIT Bimanual).

    esec-lam kb priors [--data ../shared/data]

rewrites ``kb/domains/<domain>/priors.lp`` (and the kitchen's noun classes); the files
are committed, so no data is needed at run time.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from kb.errors import EsecError
from kb.primitives import domain_primitives
from kb.vocabulary import IDLE

Sequence = list[str]

# ---- verb -> primitive mappings ------------------------------------------------------

#: EPIC-KITCHENS-100 verb classes (EPIC_100_verb_classes.csv, by key) -> primitives.
EPIC_100_VERBS: dict[str, tuple[str, ...]] = {
    "take": ("grasp", "lift"), "put": ("place", "release"), "wash": (), "open": ("open",),
    "close": ("close",), "insert": ("insert",), "turn-on": ("push",), "cut": ("cut",),
    "turn-off": ("push",), "pour": ("tilt", "pour"), "mix": ("stir",), "move": ("move",),
    "remove": ("remove",), "throw": ("insert",), "dry": (), "shake": ("move",),
    "scoop": ("insert", "remove"), "adjust": ("move",), "squeeze": (), "peel": ("cut",),
    "empty": ("tilt", "pour"), "press": ("push",), "flip": ("tilt",), "turn": ("tilt",),
    "check": (), "scrape": ("push",), "fill": (), "apply": ("pour",), "fold": (),
    "scrub": ("push",), "break": (), "pull": ("move",), "pat": ("push",), "lift": ("lift",),
    "hold": (), "eat": (), "wrap": (), "filter": ("pour",), "look": (), "unroll": (),
    "sort": ("move",), "hang": ("place", "release"), "sprinkle": ("tilt", "pour"), "rip": (),
    "spray": (), "cook": (), "add": ("pour",), "roll": (), "search": (), "crush": ("push",),
    "stretch": (), "knead": ("push",), "divide": ("cut",), "set": (), "feel": (),
    "rub": ("push",), "soak": (), "brush": ("push",), "sharpen": ("cut",), "drop": ("release",),
    "drink": ("tilt",), "slide": ("push",), "water": (), "gather": ("move",),
    "attach": ("insert",), "turn-down": ("push",), "coat": (), "transition": (), "wear": (),
    "measure": (), "increase": ("push",), "unscrew": ("open",), "wait": (), "lower": ("place",),
    "form": (), "smell": (), "use": (), "grate": ("cut",), "screw": ("close",),
    "let-go": ("release",), "finish": (), "stab": ("cut",), "serve": ("place",),
    "uncover": ("open",), "unwrap": (), "choose": (), "lock": ("close",), "flatten": ("push",),
    "switch": ("push",), "carry": ("move",), "season": ("pour",), "unlock": ("open",),
    "prepare": (), "bake": (), "mark": (), "bend": (), "unfreeze": (),
}

#: Assembly101 fine-grained verbs (validation_dev.csv ``verb_cls``) -> primitives;
#: an "attempt to X" counts as X.
ASSEMBLY101_VERBS: dict[str, tuple[str, ...]] = {
    "pick up": ("grasp", "lift"), "put down": ("place", "release"), "inspect": (),
    "rotate": ("tilt",), "unscrew": ("unscrew",), "position": ("position",), "screw": ("screw",),
    "remove": ("remove",), "position screw on": ("position",), "remove screw from": ("unscrew",),
    "pass": ("move",), "attempt to position": ("position",), "push": ("push",),
    "tilt up": ("tilt",), "attempt to remove": ("remove",), "tilt down": ("tilt",),
    "pull": ("remove",), "attempt to pick up": ("grasp", "lift"), "clap": (),
    "attempt to unscrew": ("unscrew",), "attempt to put down": ("place", "release"),
    "spin": (), "attempt to screw": ("screw",), "shake": ("move",),
}

#: KIT Bimanual Actions (per hand) -> primitives; ``idle`` is the idle state.
KIT_BIMANUAL_ACTIONS: dict[str, tuple[str, ...]] = {
    "idle": (IDLE,), "approach": ("approach",), "retreat": ("retreat",), "lift": ("grasp", "lift"),
    "place": ("place", "release"), "hold": (), "pour": ("tilt", "pour"), "cut": ("cut",),
    "saw": ("cut",), "hammer": ("push",), "stir": ("stir",), "screw": ("push",), "drink": ("tilt",),
    "wipe": ("push",),
}

class DataMissing(EsecError, FileNotFoundError):
    """An annotation file the priors are learned from is not there."""


def _require(path: Path) -> Path:
    if not path.is_file():
        raise DataMissing(f"{path} is missing; point --data at the shared data folder")
    return path


def expand(labels: Iterable[str], mapping: dict[str, tuple[str, ...]]) -> Sequence:
    """The primitives of a sequence of verb labels (an unmapped verb is an error, never skipped)."""
    out: Sequence = []
    for label in labels:
        if label not in mapping:
            raise ValueError(f"verb {label!r} has no entry in the mapping")
        out.extend(mapping[label])
    return out


# ---- the datasets as sequences of primitives -------------------------------------------


def epic_100_actions(data: Path) -> dict[str, list[str]]:
    """Per EPIC-100 training video (RULSTM full train labels), its verbs in time order."""
    root = data / "epic-kitchens-100"
    with _require(root / "EPIC_100_verb_classes.csv").open() as f:
        verbs = {int(row["id"]): row["key"] for row in csv.DictReader(f)}
    by_video: dict[str, list[tuple[int, str]]] = {}
    with _require(root / "rulstm_ek100" / "training.csv").open() as f:
        for _, video, start, _, verb, *_ in csv.reader(f):
            by_video.setdefault(video, []).append((int(start), verbs[int(verb)]))
    return {video: [v for _, v in sorted(by_video[video])] for video in sorted(by_video)}


def assembly101_actions(data: Path) -> dict[str, list[str]]:
    """Per Assembly101 recording of ``validation_dev.csv``, its verbs in time order."""
    by_video: dict[str, list[tuple[int, str]]] = {}
    with _require(data / "assembly101" / "fine-grained" / "validation_dev.csv").open() as f:
        for row in csv.DictReader(f):
            by_video.setdefault(row["video"], []).append((int(row["start_frame"]), row["verb_cls"]))
    return {video: [v for _, v in sorted(by_video[video])] for video in sorted(by_video)}


def epic_100_sequences(data: Path) -> Iterator[Sequence]:
    """One sequence of primitives per EPIC-100 training video, in time order."""
    for verbs in epic_100_actions(data).values():
        yield expand(verbs, EPIC_100_VERBS)


def assembly101_sequences(data: Path) -> Iterator[Sequence]:
    """One sequence of primitives per Assembly101 recording, in time order."""
    for verbs in assembly101_actions(data).values():
        yield expand(verbs, ASSEMBLY101_VERBS)


def kit_bimanual_actions(data: Path) -> dict[str, list[str]]:
    """Per KIT Bimanual take and hand (``subject/task/take/hand``), its actions in time order."""
    takes = json.loads(_require(data / "kit-bimanual-actions" / "transformed_full_data_fixed.json").read_text())
    out = {}
    for take in takes:
        for hand in ("left_hand", "right_hand"):
            actions = sorted((a["start_frame"], a["action"]) for a in take["actions"]
                             if a["actor"] == hand and a["action"] is not None)
            out[f"{take['subject']}/{take['task']}/{take['take']}/{hand}"] = [a for _, a in actions]
    return out


def kit_bimanual_sequences(data: Path) -> Iterator[Sequence]:
    """One sequence per KIT Bimanual take and hand, in time order."""
    for actions in kit_bimanual_actions(data).values():
        yield expand(actions, KIT_BIMANUAL_ACTIONS)


# ---- counting ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Transitions:
    primitives: tuple[str, ...]
    pairs: Counter[tuple[str, str]]
    unigrams: Counter[str]
    sequences: int

    @classmethod
    def count(cls, sequences: Iterable[Sequence], primitives: tuple[str, ...]) -> Transitions:
        pairs: Counter[tuple[str, str]] = Counter()
        unigrams: Counter[str] = Counter()
        n = 0
        for seq in sequences:
            n += 1
            unigrams.update(p for p in seq if p != IDLE)
            pairs.update((a, b) for a, b in itertools.pairwise(seq) if b != IDLE)
        unknown = {p for pair in pairs for p in pair} - set(primitives) - {IDLE}
        if unknown:
            raise ValueError(f"mapped primitives {sorted(unknown)} are not in the domain's library")
        return cls(primitives, pairs, unigrams, n)

    def probability(self, before: str, after: str) -> float:
        """P(after | before), add-one smoothed; ``idle`` falls back to unigrams without data."""
        row = {p: self.pairs[(before, p)] for p in self.primitives}
        if before == IDLE and not any(row.values()):
            row = {p: self.unigrams[p] for p in self.primitives}
        return (row[after] + 1) / (sum(row.values()) + len(self.primitives))

    def permille(self) -> dict[tuple[str, str], int]:
        return {(a, b): round(1000 * self.probability(a, b))
                for a in self.primitives + (IDLE,) for b in self.primitives}


SOURCES = {
    "kitchen": ("EPIC-KITCHENS-100 rulstm_ek100/training.csv", epic_100_sequences),
    "assembly": ("Assembly101 fine-grained/validation_dev.csv", assembly101_sequences),
    "tabletop": ("KIT Bimanual Actions transformed_full_data_fixed.json", kit_bimanual_sequences),
}


def prior_program(domain: str, data: Path) -> str:
    """The text of ``kb/domains/<domain>/priors.lp``."""
    source, sequences = SOURCES[domain]
    t = Transitions.count(sequences(data), domain_primitives(domain))
    lines = [
        "% " + "=" * 77,
        f"% esec-lam knowledge base :: {domain} :: transition priors psi (GENERATED, do not edit)",
        "% " + "-" * 77,
        f"% Regenerate with `esec-lam kb priors`. Source: {source}",
        f"% ({t.sequences} sequences, {sum(t.pairs.values())} transitions between mapped primitives;",
        "% verb mapping in kb/priors.py). prior(P0, P, W): P(P follows P0), permille,",
        f"% add-one smoothed over the {len(t.primitives)} primitives of the domain.",
        "% " + "=" * 77,
    ]
    for (a, b), w in t.permille().items():
        lines.append(f"prior({a}, {b}, {w}).")
    return "\n".join(lines) + "\n"


# ---- EPIC-100 noun classes: the kitchen's categories ------------------------------------


def noun_program(data: Path) -> str:
    """The text of ``kb/domains/kitchen/nouns.lp``: every EPIC-100 noun class and its group."""
    from kb.schema import category_constant  # the one spelling of categories

    path = _require(data / "epic-kitchens-100" / "EPIC_100_noun_classes.csv")
    with path.open() as f:
        rows = list(csv.DictReader(f))
    lines = [
        "% " + "=" * 77,
        "% esec-lam knowledge base :: kitchen :: EPIC-100 noun classes (GENERATED, do not edit)",
        "% " + "-" * 77,
        "% Regenerate with `esec-lam kb priors`. Source: EPIC_100_noun_classes.csv",
        f"% ({len(rows)} classes). epic_noun(C, G): category C belongs to EPIC's group G;",
        "% kitchen/affordances.lp turns groups into affordance and role priors.",
        "% " + "=" * 77,
    ]
    lines += [f"epic_noun({category_constant(r['key'])}, {category_constant(r['category'])}).  % {r['key']}"
              for r in rows]
    return "\n".join(lines) + "\n"


def write_generated(data: Path, root: Path) -> list[Path]:
    """Rewrite every data-derived rule file (priors of each domain, the kitchen's nouns)."""
    texts = {root / "domains" / d / "priors.lp": prior_program(d, data) for d in SOURCES}
    texts[root / "domains" / "kitchen" / "nouns.lp"] = noun_program(data)
    for path, text in texts.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".lp.tmp")
        tmp.write_text(text)
        tmp.replace(path)  # atomic: a failed run never leaves half a file
    return list(texts)
