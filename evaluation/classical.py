"""The classical eSEC baseline (Aksoy et al. 2011; Ziaeetabar et al. 2017), re-implemented.

An eSEC is a matrix: one row per pair of objects, one column per event, each cell the
pair's (contact, SSR, DSR) values, without confidences. Rows are the pairs of the scene's
roles in a fixed order, so that matrices of different scenes line up (the classical papers
assign the roles by hand; here they are read off the chain by fixed rules, ``roles_of``):

    hand      the object of category hand (the first, where several)
    support   the first object (by id) of a support category (table, counter, ...)
    main      the first object the hand touches (else the first it gets close to)
    other     the first remaining object

Recognition is nearest-template matching. A template is the sub-matrix of one labelled
primitive occurrence in the train chains: the columns of its events, preceded by the
column before it (the transition into it). A query is the columns (k-1, k) of event k. The
shorter of two matrices is padded by repeating its last column; the distance of two cells
is the share of the three relation types whose values differ; the distance of two matrices
the mean over cells; the query takes the label of the nearest template (ties: the label
with more templates, then by name).

Prediction (Ziaeetabar et al. 2018 predict from partial eSECs the same way): each template
also keeps the primitive that followed its occurrence in its train chain; the next primitive
at event k is that of the nearest template, and the ranking (Top-5) the distinct followers
of the templates in order of distance.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kb.vocabulary import MANIPULATOR_CATEGORIES, RELATION_TYPES, RELATION_VALUES, SSR_CONVERSE

SUPPORTS = ("table", "counter", "worktop", "board", "shelf", "tray")
ROWS = (("hand", "main"), ("hand", "support"), ("main", "support"), ("hand", "other"), ("main", "other"),
        ("other", "support"))
_INDEX = {t: {v: i for i, v in enumerate(RELATION_VALUES[t])} for t in RELATION_TYPES}


def roles_of(chain: dict[str, Any]) -> dict[str, str]:
    """role -> object id (module doc); roles with no object are absent."""
    objects = chain["objects"]
    roles: dict[str, str] = {}
    hands = [o["id"] for o in objects if o["category"] in MANIPULATOR_CATEGORIES]
    if hands:
        roles["hand"] = hands[0]
    supports = [o["id"] for o in objects if o["category"] in SUPPORTS]
    if supports:
        roles["support"] = sorted(supports)[0]
    rest = [o["id"] for o in objects if o["id"] not in roles.values()]
    if "hand" in roles:
        for wanted in ("T", "getting_close"):
            for event in chain["events"]:
                near = [r for r in event["relations"] if r["value"] == wanted and roles["hand"] in
                        (r["subject"], r["object"]) and ({r["subject"], r["object"]} - {roles["hand"]}) & set(rest)]
                if near:
                    r = near[0]
                    roles["main"] = r["object"] if r["subject"] == roles["hand"] else r["subject"]
                    break
            if "main" in roles:
                break
    if "main" not in roles and rest:
        roles["main"] = rest[0]
    others = [o for o in rest if o != roles.get("main")]
    if others:
        roles["other"] = others[0]
    return roles


def matrix(chain: dict[str, Any]) -> np.ndarray:
    """(rows, events, 3) value indices of the chain's eSEC; UNK where a pair or role is absent."""
    roles = roles_of(chain)
    unknown = [len(RELATION_VALUES[t]) - 1 for t in RELATION_TYPES]
    out = np.tile(np.array(unknown, np.int8), (len(ROWS), len(chain["events"]), 1))
    row_of = {(roles[a], roles[b]): (i, False) for i, (a, b) in enumerate(ROWS) if a in roles and b in roles}
    row_of.update({(roles[b], roles[a]): (i, True) for i, (a, b) in enumerate(ROWS) if a in roles and b in roles})
    # a cell is read from the pair's own order first; the other order fills it only where the
    # chain gave none (an SSR through its converse; `around`, written for both orders, is kept)
    for flipped in (False, True):
        for k, event in enumerate(chain["events"]):
            for r in event["relations"]:
                found = row_of.get((r["subject"], r["object"]))
                if found is None or found[1] != flipped:
                    continue
                t = RELATION_TYPES.index(r["type"])
                if flipped and out[found[0], k, t] != unknown[t]:
                    continue
                value = SSR_CONVERSE.get(r["value"], r["value"]) if flipped and r["type"] == "ssr" else r["value"]
                out[found[0], k, t] = _INDEX[r["type"]][value]
    return out


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean cell distance, the shorter padded with its last column."""
    width = max(a.shape[1], b.shape[1])
    a, b = (np.concatenate([m, np.repeat(m[:, -1:], width - m.shape[1], axis=1)], axis=1) for m in (a, b))
    return float((a != b).mean())


@dataclass
class ClassicalESEC:
    """Nearest-template recognition of the primitive at each event."""

    templates: list[tuple[str, np.ndarray]] = field(default_factory=list)
    following: list[str | None] = field(default_factory=list)  # per template: the primitive after it

    def fit(self, chains: Iterable[tuple[dict[str, Any], Sequence[str]]]) -> ClassicalESEC:
        """``chains``: (esec/1 document, the label of each of its events)."""
        for chain, labels in chains:
            m = matrix(chain)
            k = 1
            while k < len(labels):
                end = k
                while end + 1 < len(labels) and labels[end + 1] == labels[k]:
                    end += 1
                self.templates.append((labels[k], m[:, k - 1:end + 1]))
                self.following.append(labels[end + 1] if end + 1 < len(labels) else None)
                k = end + 1
        self.counts = Counter(label for label, _ in self.templates)
        return self

    def _ranked(self, chain: dict[str, Any]) -> list[list[tuple[float, int, str, int]]]:
        """Per event k >= 1: every template as (distance, -count of its label, label, index), nearest first."""
        if not self.templates:
            raise ValueError("the classical eSEC has no templates: fit it on labelled chains first")
        m = matrix(chain)
        return [sorted((distance(m[:, k - 1:k + 1], t), -self.counts[label], label, i)
                       for i, (label, t) in enumerate(self.templates)) for k in range(1, m.shape[1])]

    def recognise(self, chain: dict[str, Any]) -> list[str | None]:
        """The label of each event k >= 1 (None at event 0, which has no transition)."""
        return [None, *(ranked[0][2] for ranked in self._ranked(chain))]

    def ranked(self, chain: dict[str, Any], top: int = 5) -> list[list[str]]:
        """The distinct labels of each event k >= 1 in the order of their nearest template (Top-5;
        the first is ``recognise``'s); empty at event 0."""
        return [[], *(list(dict.fromkeys(label for _, _, label, _ in ranked))[:top] for ranked in self._ranked(chain))]

    def predict(self, chain: dict[str, Any], top: int = 5) -> list[list[str]]:
        """The next primitive at each event k >= 1, ranked (empty at event 0)."""
        out: list[list[str]] = [[]]
        for ranked in self._ranked(chain):
            followers = (self.following[i] for *_, i in ranked)
            out.append(list(dict.fromkeys(f for f in followers if f is not None))[:top])
        return out
