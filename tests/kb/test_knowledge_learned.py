"""A domain's shipped learned libraries (kb/knowledge.py): each decides the chains of the
manipulators it was learned for (learned_for/1), the domain's own rules every other chain."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from kb import KnowledgeBase, Options, Reasoner, RuleError, parse_chain
from kb.facts import decision_facts
from kb.knowledge import DEFAULT_ROOT, domain_files, learned_files
from kb.schema import SymbolTable
from tests.conftest import copy_kb
from tests.kb.scenarios import SCENES, as_gripper, chain

REPO = Path(__file__).resolve().parents[2]
SHIPPED = DEFAULT_ROOT / "domains" / "tabletop" / "learned" / "metaworld.lp"


@pytest.fixture(scope="module")
def installed() -> KnowledgeBase:
    return KnowledgeBase.load("tabletop")


def test_the_tabletop_domain_ships_the_metaworld_library_for_grippers(installed):
    assert learned_files("tabletop") == [SHIPPED]
    (learned,) = installed.learned_libraries
    assert learned.files == (*installed.files, SHIPPED) and learned.library.learned_for == {"gripper"}
    assert "grasp" in learned.library.learned and not installed.library.learned
    assert all(not KnowledgeBase.load(d).learned_libraries for d in ("kitchen", "assembly"))


@pytest.mark.parametrize("scene", SCENES[:4], ids=lambda s: s.name)
def test_a_gripper_chain_is_decided_by_the_learned_library_a_hand_chain_by_the_written(installed, scene):
    hand, gripper = (parse_chain(d) for d in ({**chain(scene), "domain": "tabletop"}, as_gripper(chain(scene))))
    written = Reasoner(KnowledgeBase.from_files("tabletop", domain_files("tabletop")))
    learned = Reasoner(KnowledgeBase.from_files("tabletop", [*domain_files("tabletop"), SHIPPED]))
    reasoner, options = Reasoner(installed), Options(horizon=1)
    by_hand, by_gripper = reasoner.decide(hand, options), reasoner.decide(gripper, options)
    assert by_hand.library is None and by_hand.per_event == written.decide(hand, options).per_event
    assert by_gripper.library == "domains/tabletop/learned/metaworld.lp"
    assert by_gripper.per_event == learned.decide(gripper, options).per_event
    assert "library" not in by_hand.data() and by_gripper.data()["library"] == by_gripper.library


def test_plain_clingo_with_the_learned_file_gives_the_services_current(installed):
    """The expert's path for a gripper's chain: the domain's files and the learned one, as written."""
    doc = parse_chain(as_gripper(chain(SCENES[1])))
    files = [str(p.relative_to(REPO)) for p in installed.for_chain(doc).files]
    out = subprocess.run([sys.executable, "-m", "clingo", *files, "-", "--outf=0", "-V0"],
                         input=decision_facts(doc, 1), capture_output=True, text=True, cwd=REPO, timeout=120)
    lines = out.stdout.splitlines()
    assert "OPTIMUM FOUND" in lines, out.stdout + out.stderr
    answer = [line for line in lines[: lines.index("OPTIMUM FOUND")] if not line.startswith("Optimization")][-1]
    decision = Reasoner(installed).decide_event(doc, 1, Options(horizon=1))
    found = re.search(r"current\((\w+),\(([^)]*)\)\)", answer)
    table = SymbolTable.of(doc)
    if decision.current.primitive == "idle":
        assert found is None, answer
    else:
        assert found, answer
        assert (found[1], found[2].split(",")) == (decision.current.primitive,
                                                   [table.to_asp[a] for a in decision.current.args])


def test_a_shipped_learned_file_that_names_no_manipulator_is_refused(tmp_path):
    root = copy_kb(tmp_path)
    learned = root / "domains" / "tabletop" / "learned" / "metaworld.lp"
    learned.write_text(re.sub(r"^learned_for\(\w+\)\.$", "", learned.read_text(), flags=re.M))
    with pytest.raises(RuleError, match=r"metaworld\.lp.*learned_for/1"):
        KnowledgeBase.load("tabletop", root)
    shutil.rmtree(learned.parent)  # without the folder the domain is its written files alone
    assert not KnowledgeBase.load("tabletop", root).learned_libraries


def test_a_broken_learned_file_is_a_rule_error_naming_it(tmp_path):
    root = copy_kb(tmp_path)
    learned = root / "domains" / "tabletop" / "learned" / "metaworld.lp"
    learned.write_text(learned.read_text() + "\npre(grasp, contact, 1, 2, t.\n")
    with pytest.raises(RuleError) as caught:
        KnowledgeBase.load("tabletop", root)
    assert any(d.file.endswith("metaworld.lp") and d.severity == "error" for d in caught.value.diagnostics)
