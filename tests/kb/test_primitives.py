"""The primitives are read from the rule files: a new one in a domain folder needs no Python edit."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from kb import KnowledgeBase, Options, Reasoner, RuleError, parse_chain
from kb.knowledge import DEFAULT_ROOT, available_domains
from kb.primitives import CORE_PRIMITIVES, DOMAIN_PRIMITIVES, core_primitives, domain_primitives, primitives
from tests.kb.scenarios import instance

#: The README's worked example: push with a held tool on the surface it rests on.
WIPE = """\
% ---- wipe(M, T, S): a held cloth or sponge slides over the surface it rests on ----
signature(wipe, manipulator, tool, support).
pre(wipe,  contact, 1, 2, t).
pre(wipe,  contact, 2, 3, t).
pre(wipe,  ssr,     2, 3, on).
pre(wipe,  dsr,     2, 3, halting_together).
post(wipe, dsr,     2, 3, fixed_moving_together).
cue(wipe, 2, absorbent).
template(wipe, "the {r1} {a1} wipes {a3} with {a2}").
affords_category(C, absorbent, 900) :- C = (sponge; cloth; towel).
"""


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """The shipped library with one more domain, `cleaning`: the kitchen's files and wipe.lp."""
    root = tmp_path_factory.mktemp("kb")
    shutil.copytree(DEFAULT_ROOT / "rules", root / "rules")
    shutil.copytree(DEFAULT_ROOT / "domains", root / "domains")
    shutil.copytree(DEFAULT_ROOT / "domains" / "kitchen", root / "domains" / "cleaning")
    (root / "domains" / "cleaning" / "wipe.lp").write_text(WIPE)
    return root


def test_the_lists_are_the_rule_files_signatures_in_their_order():
    assert CORE_PRIMITIVES[:3] == ("approach", "grasp", "lift") and len(CORE_PRIMITIVES) == 16
    assert set(DOMAIN_PRIMITIVES) == set(available_domains())
    assert DOMAIN_PRIMITIVES["kitchen"] == CORE_PRIMITIVES
    assert DOMAIN_PRIMITIVES["assembly"] == (*CORE_PRIMITIVES, "position", "screw", "unscrew")
    assert DOMAIN_PRIMITIVES["tabletop"] == (*CORE_PRIMITIVES, "press")


@pytest.mark.parametrize("domain", sorted(DOMAIN_PRIMITIVES))
def test_the_lists_agree_with_what_the_solver_loads(domain):
    library = KnowledgeBase.load(domain).library
    assert set(library.signatures) == set(DOMAIN_PRIMITIVES[domain])
    assert set(library.templates) == {*DOMAIN_PRIMITIVES[domain], "default"}  # a template in every block


def test_a_primitive_added_in_a_domain_folder_is_listed(root):
    assert core_primitives(root) == CORE_PRIMITIVES
    assert domain_primitives("cleaning", root) == (*CORE_PRIMITIVES, "wipe")
    assert domain_primitives("kitchen", root) == CORE_PRIMITIVES


def _sliding(tool: str, category: str, tool_on_table: float = 0.9) -> dict:
    """A hand slides `tool` over the table: the relations both push and wipe ask for."""

    def rel(ty, a, b, v, c=0.9):
        return {"type": ty, "subject": a, "object": b, "value": v, "confidence": c}

    resting = [rel("contact", "hand", tool, "T"), rel("contact", tool, "table", "T"),
               rel("ssr", tool, "table", "on", tool_on_table)]
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": "hand", "category": "hand"}, {"id": tool, "category": category},
                        {"id": "table", "category": "table"}],
            "events": [{"k": 0, "relations": [*resting, rel("dsr", tool, "table", "halting_together")]},
                       {"k": 1, "relations": [*resting, rel("dsr", tool, "table", "fixed_moving_together")]}]}


def _decide(kb: KnowledgeBase, document: dict, explain: bool = False):
    return Reasoner(kb).decide(parse_chain(document), Options(horizon=1, explain=explain))


def _current(kb: KnowledgeBase, document: dict):
    return _decide(kb, document).current


@pytest.mark.parametrize(("tool", "category", "on_confidence", "expected"), [
    # an exact tie with push: the primitive that speaks about more relations (5 to 4) wins
    ("sponge", "sponge", 0.9, "wipe(hand, sponge, table)"),
    # the extra relation weaker than the others' mean: wipe's mean falls below push's
    ("sponge", "sponge", 0.7, "push(hand, sponge, table)"),
    # a cup is no tool: wipe has no instance, push is what happens
    ("cup", "cup", 0.9, "push(hand, cup, table)"),
])
def test_an_added_primitive_is_decided_against_its_look_alike(root, tool, category, on_confidence, expected):
    kb = KnowledgeBase.load("cleaning", root)
    current = _current(kb, _sliding(tool, category, on_confidence))
    assert instance(current) == expected


def test_the_added_primitive_is_said_by_its_template_and_absent_elsewhere(root):
    decision = _decide(KnowledgeBase.load("cleaning", root), _sliding("sponge", "sponge"), explain=True)
    assert decision.explanation.text.startswith("At event 1 the manipulator hand wipes table with sponge")
    shipped = _current(KnowledgeBase.load("kitchen"), _sliding("sponge", "sponge"))
    assert instance(shipped) == "push(hand, sponge, table)"


def test_a_file_that_does_not_parse_is_a_rule_error(tmp_path):
    bad = tmp_path / "bad.lp"
    bad.write_text("signature(wipe, manipulator.\n")
    with pytest.raises(RuleError, match=r"bad\.lp"):
        primitives([bad])
