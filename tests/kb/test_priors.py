"""The verb mappings cover the datasets; the committed priors are what the data gives."""

from __future__ import annotations

import csv

import pytest

from kb.knowledge import DEFAULT_ROOT
from kb.primitives import DOMAIN_PRIMITIVES
from kb.priors import (
    ASSEMBLY101_VERBS,
    EPIC_100_VERBS,
    KIT_BIMANUAL_ACTIONS,
    Transitions,
    noun_program,
    prior_program,
)
from tests.conftest import SHARED_DATA, shared_data


def test_epic_mapping_covers_the_97_verb_classes():
    with shared_data("epic-kitchens-100", "EPIC_100_verb_classes.csv").open() as f:
        verbs = [row["key"] for row in csv.DictReader(f)]
    assert len(verbs) == 97 and set(verbs) == set(EPIC_100_VERBS)


def test_assembly_mapping_covers_the_24_verbs():
    with shared_data("assembly101", "fine-grained", "actions.csv").open() as f:
        verbs = {row["verb_cls"] for row in csv.DictReader(f)}
    assert len(verbs) == 24 and verbs == set(ASSEMBLY101_VERBS)


@pytest.mark.parametrize(("mapping", "domain"), [(EPIC_100_VERBS, "kitchen"), (ASSEMBLY101_VERBS, "assembly"),
                                                 (KIT_BIMANUAL_ACTIONS, "tabletop")])
def test_mappings_name_primitives_of_their_domain(mapping, domain):
    named = {p for seq in mapping.values() for p in seq} - {"idle"}
    assert named <= set(DOMAIN_PRIMITIVES[domain])


def test_smoothing():
    t = Transitions.count([["grasp", "lift", "place"], ["grasp", "lift"]], ("grasp", "lift", "place"))
    assert t.probability("grasp", "lift") == (2 + 1) / (2 + 3)
    assert t.probability("place", "grasp") == 1 / 3  # no data: uniform
    assert t.probability("idle", "grasp") == (2 + 1) / (5 + 3)  # unigrams
    with pytest.raises(ValueError, match="not in the domain"):
        Transitions.count([["grasp", "fly"]], ("grasp",))


@pytest.mark.parametrize("domain", ["kitchen", "assembly", "tabletop"])
def test_committed_priors_are_regenerated_from_the_data(domain):
    shared_data()
    committed = (DEFAULT_ROOT / "domains" / domain / "priors.lp").read_text()
    assert prior_program(domain, SHARED_DATA) == committed


def test_committed_nouns_are_regenerated_from_the_data():
    shared_data("epic-kitchens-100")
    assert noun_program(SHARED_DATA) == (DEFAULT_ROOT / "domains" / "kitchen" / "nouns.lp").read_text()
