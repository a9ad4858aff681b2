"""Rule files: loading (refused where the checker finds errors), the domains, the vocabulary coverage."""

from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import pytest

from kb import KnowledgeBase, Options, Reasoner, RuleError, UnknownDomain, parse_chain
from kb.knowledge import DEFAULT_ROOT, domain_files
from kb.primitives import CORE_PRIMITIVES, DOMAIN_PRIMITIVES
from kb.schema import category_constant
from kb.vocabulary import DOMAINS
from tests.conftest import shared_data
from tests.kb.scenarios import SCENES, chain, instance


def overlay(tmp_path: Path, text: str, domain: str = "custom") -> Path:
    """A copy of the knowledge base with one extra domain made of ``text``."""
    root = tmp_path / "kb"
    shutil.copytree(DEFAULT_ROOT / "rules", root / "rules")
    shutil.copytree(DEFAULT_ROOT / "domains" / "kitchen", root / "domains" / domain)
    (root / "domains" / domain / "extra.lp").write_text(text)
    return root


def test_refused_rules_do_not_load(tmp_path):
    root = overlay(tmp_path, "#script (python)\ndef main(prg): pass\n#end.\n")
    with pytest.raises(RuleError, match=r"extra\.lp:1:1: error: #script blocks are refused"):
        KnowledgeBase.load("custom", root)


@pytest.mark.parametrize(("text", "message"), [
    ("".join(f"pre(grasp, contact, 1, 2, v{i}).\n" for i in range(10)), "at most 10"),
    ("signature(float, manipulator, patient, patient).\npre(float, contact, 1, 2, t).\n", "at least two pairs"),
])
def test_library_limits(tmp_path, text, message):
    with pytest.raises(RuleError, match=message):
        KnowledgeBase.load("custom", overlay(tmp_path, text))


def test_unknown_domain_names_the_installed_ones():
    with pytest.raises(UnknownDomain, match="unknown domain 'space'; installed: assembly, kitchen, tabletop"):
        KnowledgeBase.load("space")


@pytest.mark.parametrize("domain", DOMAINS)
def test_domains_define_the_core_library_and_learned_priors(domain):
    library = KnowledgeBase.load(domain).library
    assert set(CORE_PRIMITIVES) <= set(library.signatures)
    assert set(library.signatures) == set(DOMAIN_PRIMITIVES[domain])
    for before in [*DOMAIN_PRIMITIVES[domain], "idle"]:
        row = [library.priors[(before, after)] for after in DOMAIN_PRIMITIVES[domain]]
        assert abs(sum(row) - 1000) <= len(row), (before, sum(row))


def test_assembly_recognises_screwing():
    doc = chain(SCENES[0])
    doc["domain"] = "assembly"
    doc["objects"] = [{"id": "hand", "category": "hand"}, {"id": "screw", "category": "screw"},
                      {"id": "wheel", "category": "wheel"}]

    def rel(ty, a, b, v, c=0.9):
        return {"type": ty, "subject": a, "object": b, "value": v, "confidence": c}

    held = [rel("contact", "hand", "screw", "T"), rel("dsr", "hand", "screw", "moving_together")]
    doc["events"] = [
        {"k": 0, "relations": [*held, rel("contact", "screw", "wheel", "T"), rel("ssr", "screw", "wheel", "on")]},
        {"k": 1, "relations": [*held, rel("contact", "screw", "wheel", "T"), rel("ssr", "screw", "wheel", "inside"),
                               rel("dsr", "screw", "wheel", "fixed_moving_together")]}]
    decision = Reasoner(KnowledgeBase.load("assembly")).decide(parse_chain(doc), Options(horizon=1))
    assert instance(decision.current) == "screw(hand, screw, wheel)"


def test_a_new_rule_file_changes_the_decision_without_code(tmp_path):
    """A domain expert adds a primitive in a file of its own; the reasoner picks it up."""
    root = overlay(tmp_path, """
signature(nudge, manipulator, patient).
pre(nudge,  contact, 1, 2, n).
pre(nudge,  dsr,     1, 2, getting_close).
post(nudge, contact, 1, 2, t).
post(nudge, dsr,     1, 2, halting_together).
post(nudge, ssr,     1, 2, above).
cue(nudge, 2, graspable).
""")
    doc = chain(SCENES[1])  # grasp, where the hand also ends above the cup: nudge explains more
    doc["events"][1]["relations"].append(
        {"type": "ssr", "subject": "hand", "object": "cup", "value": "above", "confidence": 0.9})
    decision = Reasoner(KnowledgeBase.load("custom", root)).decide(parse_chain(doc), Options(horizon=1))
    assert instance(decision.current) == "nudge(hand, cup)"


def test_every_epic_noun_class_has_a_category():
    library = KnowledgeBase.load("kitchen").library
    with shared_data("epic-kitchens-100", "EPIC_100_noun_classes.csv").open() as f:
        nouns = [category_constant(row["key"]) for row in csv.DictReader(f)]
    nouns_lp = (DEFAULT_ROOT / "domains" / "kitchen" / "nouns.lp").read_text()
    assert len(nouns) == 300 and all(f"epic_noun({n}, " in nouns_lp for n in nouns)
    affordances_lp = (DEFAULT_ROOT / "domains" / "kitchen" / "affordances.lp").read_text()
    inert = set(re.findall(r"inert\(C\) :- C = \(([^)]*)\)", affordances_lp)[0].replace(" ", "").split(";"))
    uncovered = [n for n in nouns if n not in library.category_affordances and n not in library.category_roles]
    assert set(uncovered) == inert


def test_caller_affordances_override_the_category_priors():
    """A recipient that only the caller knows: the pot-like `thing_x` receives because the input says so."""
    scene = next(s for s in SCENES if s.name == "tilt")
    doc = chain(scene, "unknown")
    reasoner = Reasoner(KnowledgeBase.load("kitchen"))
    plain = reasoner.decide(parse_chain(doc), Options(horizon=1))
    for obj in doc["objects"]:
        if obj["id"] == "bottle":
            obj["affordances"] = {"pourable": 1.0}
        if obj["id"] == "cup":
            obj["affordances"] = {"receiving": 1.0}
    told = reasoner.decide(parse_chain(doc), Options(horizon=1))
    assert instance(told.current) == instance(plain.current) == "tilt(hand, bottle, cup)"
    assert told.current.score > plain.current.score  # the cues now hold: alpha * A_u = 0.1
    assert told.current.score - plain.current.score == pytest.approx(0.1, abs=1e-3)


def test_tabletop_gripper_presses_a_button():
    def rel(ty, a, b, v, c=0.9):
        return {"type": ty, "subject": a, "object": b, "value": v, "confidence": c}

    doc = {"format": "esec/1", "domain": "tabletop",
           "objects": [{"id": "gripper", "category": "gripper"}, {"id": "button", "category": "button"}],
           "events": [{"k": 0, "relations": [rel("contact", "gripper", "button", "N"),
                                             rel("dsr", "gripper", "button", "getting_close")]},
                      {"k": 1, "relations": [rel("contact", "gripper", "button", "T"),
                                             rel("dsr", "gripper", "button", "fixed_moving_together")]}]}
    # the hand-written press (the installed domain decides a gripper's chain with its learned library:
    # tests/kb/test_knowledge_learned.py)
    written = KnowledgeBase.from_files("tabletop", domain_files("tabletop"))
    decision = Reasoner(written).decide(parse_chain(doc), Options(horizon=1))
    assert instance(decision.current) == "press(gripper, button)"
    assert decision.roles["gripper"] == ["manipulator"]
