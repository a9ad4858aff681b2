"""Results of rule files remembered by their contents (kb/contents.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from kb.contents import ENTRIES, ByContents
from kb.knowledge import KnowledgeBase, domain_files


@pytest.fixture
def counted():
    calls: list[list[str]] = []

    def compute(files: list[Path]) -> str:
        calls.append([f.name for f in files])
        return "".join(f.read_text() for f in files)

    return ByContents(compute), calls


def test_the_same_contents_are_computed_once(tmp_path, counted):
    of, calls = counted
    rules = tmp_path / "a.lp"
    rules.write_text("p.")
    assert of([rules]) == of((rules,)) == "p."
    assert len(calls) == 1


def test_a_file_edited_in_place_is_computed_again(tmp_path, counted):
    of, calls = counted
    rules = tmp_path / "a.lp"
    rules.write_text("p.")
    of([rules])
    rules.write_text("q.")
    assert of([rules]) == "q." and len(calls) == 2


def test_the_same_contents_under_another_path_are_another_entry(tmp_path, counted):
    # findings and proofs name their files
    of, calls = counted
    (tmp_path / "a.lp").write_text("p.")
    (tmp_path / "b.lp").write_text("p.")
    of([tmp_path / "a.lp"])
    of([tmp_path / "b.lp"])
    assert calls == [["a.lp"], ["b.lp"]]


def test_an_unreadable_file_is_left_to_the_computation_to_report(tmp_path, counted):
    of, calls = counted
    with pytest.raises(FileNotFoundError):
        of([tmp_path / "missing.lp"])
    assert calls == [["missing.lp"]]


def test_at_most_entries_are_kept(tmp_path, counted):
    of, calls = counted
    files = []
    for i in range(ENTRIES + 1):
        files.append(tmp_path / f"{i}.lp")
        files[-1].write_text(f"p({i}).")
        of([files[-1]])
    of([files[0]])  # the least recently used went first
    assert len(calls) == ENTRIES + 2


def test_a_knowledge_base_edited_after_loading_is_evaluated_again(tmp_path):
    extra = tmp_path / "zz_extra.lp"
    extra.write_text("category_note(cup).\n")
    files = [*domain_files("kitchen"), extra]
    first = KnowledgeBase.from_files("kitchen", files)
    assert KnowledgeBase.from_files("kitchen", files).compiled is first.compiled  # one partial evaluation
    extra.write_text("category_note(plate).\n")
    again = KnowledgeBase.from_files("kitchen", files).compiled
    assert again is not first.compiled
    assert "category_note(plate)." in map(str, again.static)
    assert "category_note(cup)." in map(str, first.compiled.static)


def test_a_file_replaced_while_it_was_computed_is_not_kept(tmp_path):
    rules = tmp_path / "a.lp"
    rules.write_text("p.")

    def replaced_meanwhile(files: list[Path]) -> str:
        text = files[0].read_text()
        files[0].write_text("q.")  # as an install replacing the file would, between the key and the read
        return text

    of = ByContents(replaced_meanwhile)
    assert of([rules]) == "p." and not of.results
