"""esec/1 validation: every rejected document names the field and the reason."""

from __future__ import annotations

import copy

import pytest

from kb import ChainError, parse_chain
from kb.facts import decision_facts
from kb.schema import SymbolTable
from tests.conftest import edited

GOOD = {
    "format": "esec/1", "domain": "kitchen",
    "objects": [{"id": "hand", "category": "hand", "score": 0.97}, {"id": "cup", "category": "cup"}],
    "events": [{"k": 0, "frame": 0, "relations": [
        {"type": "contact", "subject": "hand", "object": "cup", "value": "N", "confidence": 0.9}]}],
}


def edit(path: str, value):
    return edited(GOOD, path, value)


REL = "events.0.relations.0"
BAD = [
    ("format", edit("format", "esec/2"), "format", "esec/1"),
    ("no objects", edit("objects", []), "objects", "at least 1"),
    ("no events", edit("events", []), "events", "at least 1"),
    ("unknown type", edit(f"{REL}.type", "touch"), "events[0].relations[0].type", "contact"),
    ("unknown value", edit(f"{REL}.value", "ontop"), "events[0].relations[0]", "'ontop' is not a contact value"),
    ("value of another type", edit(f"{REL}.value", "on"), "events[0].relations[0]", "not a contact value"),
    ("confidence > 1", edit(f"{REL}.confidence", 1.5), "events[0].relations[0].confidence", "less than or equal to 1"),
    ("confidence < 0", edit(f"{REL}.confidence", -0.1), "events[0].relations[0].confidence", "greater than or equal"),
    ("unknown object", edit(f"{REL}.object", "mug"), "events[0].relations[0].object", "'mug' is not an object id"),
    ("self relation", edit(f"{REL}.object", "hand"), "events[0].relations[0]", "both 'hand'"),
    ("duplicate id", edit("objects.1.id", "hand"), "objects[1].id", "duplicate id 'hand'"),
    ("empty id", edit("objects.1.id", ""), "objects[1].id", "at least 1 character"),
    ("long id", edit("objects.1.id", "x" * 65), "objects[1].id", "at most 64"),
    ("k not from 0", edit("events.0.k", 1), "events[0].k", "expected k=0"),
    ("extra field", edit("events.0.colour", "red"), "events[0].colour", "Extra inputs"),
    ("missing confidence", edit(f"{REL}.confidence", KeyError), "events[0].relations[0].confidence", "required"),
    ("bad domain name", edit("domain", "Kitchen!"), "domain", "pattern"),
    ("bad affordance", edit("objects.1.affordances", {"pourable": 2}), "objects[1].affordances.pourable", "less"),
    ("not an object", [1, 2], "", "valid dictionary"),
    ("label arg not an object", edit("events.0.label", {"primitive": "grasp", "args": ["hand", "mug"]}),
     "events[0].label.args[1]", "'mug' is not an object id"),
    ("label not a name", edit("events.0.label", "Grasp!"), "events[0].label.primitive", "pattern"),
    ("label without primitive", edit("events.0.label", {"args": ["hand"]}), "events[0].label.primitive", "required"),
    ("label extra field", edit("events.0.label", {"primitive": "grasp", "by": "me"}), "events[0].label.by", "Extra"),
    ("label of another type", edit("events.0.label", 3), "events[0].label", "valid dictionary"),
]


@pytest.mark.parametrize(("doc", "loc", "message"), [pytest.param(d, loc, m, id=name) for name, d, loc, m in BAD])
def test_rejected_with_field_and_reason(doc, loc, message):
    with pytest.raises(ChainError) as err:
        parse_chain(doc)
    assert any(p.loc == loc and message in p.msg for p in err.value.problems), err.value.problems


def test_duplicate_symmetric_relation_is_rejected():
    doc = copy.deepcopy(GOOD)
    doc["events"][0]["relations"].append(
        {"type": "contact", "subject": "cup", "object": "hand", "value": "T", "confidence": 0.5})
    with pytest.raises(ChainError, match=r"events\[0\].relations\[1\]: duplicate contact relation"):
        parse_chain(doc)


def test_non_consecutive_k():
    doc = copy.deepcopy(GOOD)
    doc["events"].append({"k": 2, "relations": []})
    with pytest.raises(ChainError, match=r"events\[1\].k: expected k=1"):
        parse_chain(doc)


def test_ssr_may_be_given_in_both_orders():
    doc = copy.deepcopy(GOOD)
    doc["events"][0]["relations"] += [
        {"type": "ssr", "subject": "cup", "object": "hand", "value": "below", "confidence": 0.5},
        {"type": "ssr", "subject": "hand", "object": "cup", "value": "above", "confidence": 0.5}]
    assert len(parse_chain(doc).events[0].relations) == 3


@pytest.mark.parametrize(("ids", "constants"), [
    (["hand", "cup"], ["hand", "cup"]),
    (["Right Hand", "right-hand", "right_hand"], ["right_hand", "right_hand_2", "right_hand_3"]),
    (["9", "_x", "not", "ÄÖ", "gamma"], ["o_9", "x", "o_not", "o", "o_gamma"]),
])
def test_symbol_table_is_a_safe_bijection(ids, constants):
    table = SymbolTable(ids)
    assert [table.to_asp[i] for i in ids] == constants
    assert {table.to_id[c] for c in constants} == set(ids)


def test_facts_carry_permille_weights_and_both_states():
    doc = copy.deepcopy(GOOD)
    doc["events"].append({"k": 1, "relations": [
        {"type": "contact", "subject": "hand", "object": "cup", "value": "T", "confidence": 0.925}]})
    facts = decision_facts(parse_chain(doc), 1)
    assert "rel(-1, contact, hand, cup, n, 900)." in facts
    assert "rel(0, contact, hand, cup, t, 925)." in facts
    assert "event(-1, 0)." in facts and "event(0, 1)." in facts
    assert "rel(" not in decision_facts(parse_chain(doc), 0).split("event(0, 0).")[0]


def test_labels_read_by_name_or_object_and_checked_against_a_library():
    from kb.schema import label_problems

    doc = copy.deepcopy(GOOD)
    doc["events"].append({"k": 1, "label": {"primitive": "grasp", "args": ["hand", "cup"]}, "relations": []})
    doc["events"][0]["label"] = "approach"
    chain = parse_chain(doc)
    assert chain.labelled and chain.events[0].label.primitive == "approach" and chain.events[0].label.args is None
    assert chain.events[1].label.args == ["hand", "cup"]
    assert label_problems(chain, {"approach", "grasp"}) == []
    (problem,) = label_problems(chain, {"approach"})
    assert problem.loc == "events[1].label.primitive" and "'grasp' is not a primitive" in problem.msg


def test_inference_ignores_labels(reasoner):
    from kb import Options

    doc = copy.deepcopy(GOOD)
    plain = reasoner.decide(parse_chain(doc), Options(horizon=2, explain=True))
    doc["events"][0]["label"] = {"primitive": "grasp", "args": ["hand", "cup"]}
    assert reasoner.decide(parse_chain(doc), Options(horizon=2, explain=True)) == plain
