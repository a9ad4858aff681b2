"""esec-lam batch without Ray: finding the recordings, answering one, the output file and its table.

The runs on a real Ray cluster are in test_batch_ray.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kb import Options
from kb.errors import ChainError
from kb.knowledge import DEFAULT_ROOT
from service.batch.inputs import discover
from service.batch.results import Line, Results, read_lines, segment_rows, write_table
from service.batch.work import Settings, answer, answer_line
from service.cli import main

CHAIN = DEFAULT_ROOT / "examples" / "pick_and_place.json"


@pytest.fixture
def tree(tmp_path, monkeypatch) -> Path:
    """in/a.json, in/b.mp4, in/sub/c.json, in/sub/clip.profile.json, in/.hidden/d.json, in/notes.md,
    and an RGB-D folder in/rgbd/ (rgb.txt, camera.json: one input, not searched)"""
    monkeypatch.chdir(tmp_path)
    for name in ("in/a.json", "in/b.mp4", "in/sub/c.json", "in/sub/clip.profile.json", "in/.hidden/d.json",
                 "in/notes.md", "in/rgbd/rgb.txt", "in/rgbd/camera.json"):
        Path(name).parent.mkdir(parents=True, exist_ok=True)
        Path(name).write_text("{}")
    return tmp_path


def inputs(found) -> list[tuple[str, str | None]]:
    return [(j.input, j.domain) for j in found.jobs]


@pytest.mark.parametrize(("argv", "expected", "duplicates"), [
    (["in"], [("in/a.json", None), ("in/b.mp4", None), ("in/rgbd", None), ("in/sub/c.json", None)], 0),
    (["in/sub/c.json", "in"], [("in/sub/c.json", None), ("in/a.json", None), ("in/b.mp4", None),
                               ("in/rgbd", None)], 1),
    (["in/rgbd"], [("in/rgbd", None)], 0),
    (["in/*.json"], [("in/a.json", None)], 0),
    (["in/**/*.json"], [("in/a.json", None), ("in/sub/c.json", None)], 0),
    (["in/a.json", "./in/a.json", "in/sub/../a.json"], [("in/a.json", None)], 2),
    (["in/missing.json"], [("in/missing.json", None)], 0),   # answering says it does not exist
])
def test_discovery(tree, argv, expected, duplicates):
    found = discover(argv)
    assert inputs(found) == expected and found.duplicates == duplicates
    assert all(j.path.is_absolute() for j in found.jobs)


def test_manifests_relative_to_themselves_with_csv_domains(tree):
    Path("in/list.txt").write_text("# the first two\na.json\nsub   # a folder, searched\n\n")
    Path("lists").mkdir()
    Path("lists/m.csv").write_text("path,domain\n../in/b.mp4,assembly\n../in/a.json,\n")
    found = discover(["lists/m.csv", "in/list.txt"], domain="tabletop")
    assert inputs(found) == [("lists/../in/b.mp4", "assembly"), ("lists/../in/a.json", "tabletop"),
                             ("in/sub/c.json", "tabletop")]
    assert found.duplicates == 1


@pytest.mark.parametrize(("content", "message"), [
    ("file,domain\na.json,kitchen\n", "a CSV manifest needs a 'path' column, its header is file, domain"),
    ("path\n\n,\n", "empty path"),
])
def test_bad_csv_manifest_names_the_problem(tree, content, message):
    Path("m.csv").write_text(content)
    with pytest.raises(ChainError, match=message):
        discover(["m.csv"])


def test_a_glob_that_matches_nothing_is_refused(tree):
    with pytest.raises(ChainError, match="the pattern matches nothing"):
        discover(["in/*.avi"])


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_answer_is_the_cli_response(tmp_path, capsys):
    code, out, _ = _cli(capsys, "infer", str(CHAIN), "--json", "--horizon", "2")
    line = answer(discover([str(CHAIN)]).jobs[0], Settings(options=Options(horizon=2, explain=True)))
    assert code == 0 and line["ok"] and line["input"] == str(CHAIN)
    assert line["response"] == json.loads(out) and line["seconds"] > 0


def test_a_task_returns_its_line_encoded():
    job = discover([str(CHAIN)]).jobs[0]
    encoded = answer_line(job, Settings())
    assert (encoded.input, encoded.ok) == (str(CHAIN), True) and "\n" not in encoded.text
    decoded = json.loads(encoded.text)
    assert decoded["response"] == answer(job, Settings())["response"] and set(decoded) == {"input", "ok", "response",
                                                                                             "seconds"}


@pytest.mark.parametrize(("content", "domain", "kind", "detail"), [
    ("{", None, "input", "is not JSON"),
    ('{"format": "detections/1", "frames": []}', None, "input", "width: Field required"),
    (CHAIN.read_text(), "space", "kb", "unknown domain 'space'"),
])
def test_a_bad_input_is_its_error_line(tmp_path, content, domain, kind, detail):
    path = tmp_path / "x.json"
    path.write_text(content)
    line = answer(discover([str(path)], domain).jobs[0], Settings())
    assert line["ok"] is False and line["error"]["kind"] == kind and detail in line["error"]["detail"]
    assert set(line) == {"input", "ok", "error", "seconds"}


def test_output_is_never_overwritten_without_resume(tmp_path):
    out = tmp_path / "r.jsonl"
    out.write_text('{"input": "a", "ok": true, "response": {}, "seconds": 1}\n')
    with pytest.raises(ChainError, match="exists: --resume"):
        Results.open(out)


def test_resume_keeps_answers_and_drops_cut_lines_and_lost_workers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = Path("r.jsonl")
    lines = [{"input": "a.json", "ok": True, "response": {}, "seconds": 1},
             {"input": "b.json", "ok": False, "error": {"kind": "input", "detail": "x"}, "seconds": 1},
             {"input": "c.json", "ok": False, "error": {"kind": "worker", "detail": "died"}, "seconds": 1}]
    out.write_text("".join(json.dumps(x) + "\n" for x in lines) + '{"input": "d.json", "ok": tr')
    with Results.open(out, resume=True) as results:
        assert results.answered == {str(tmp_path / "a.json"), str(tmp_path / "b.json")} and results.dropped == 2
        results.write(Line.of({"input": "c.json", "ok": True, "response": {}, "seconds": 2}))
    assert [x["input"] for x in read_lines(out)] == ["a.json", "b.json", "c.json"]
    assert out.read_text().endswith("\n")


def test_segment_table(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    out, table = tmp_path / "r.jsonl", tmp_path / "s.parquet"
    line = answer(discover([str(CHAIN)]).jobs[0], Settings())
    bad = {"input": "x", "ok": False, "error": {"kind": "input", "detail": "x"}, "seconds": 0}
    out.write_text(json.dumps(line) + "\n" + json.dumps(bad) + "\n")
    assert write_table(out, table) == len(line["response"]["segments"])
    rows = pq.read_table(table).to_pylist()
    assert rows == segment_rows([line])
    events = json.loads(CHAIN.read_text())["events"]
    first, per_event = rows[1], line["response"]["per_event"]
    segment = line["response"]["segments"][1]
    assert first["primitive"] == segment["primitive"] and first["args"] == segment["args"]
    assert (first["from_frame"], first["to_frame"]) == (events[segment["from_k"]]["frame"],
                                                         events[segment["to_k"]]["frame"])
    assert first["score"] == pytest.approx(sum(per_event[k]["current"]["score"]
                                               for k in range(segment["from_k"], segment["to_k"] + 1))
                                           / (segment["to_k"] - segment["from_k"] + 1), abs=1e-4)


@pytest.mark.parametrize(("argv", "status", "message"), [
    (["EXISTING"], 2, "exists: --resume answers only the inputs it lacks"),
    (["EMPTY"], 2, "INPUT: no recordings in"),
    (["EMPTY", "--domain", "space"], 1, "unknown domain 'space'"),   # as infer: the knowledge base's failure
    (["EMPTY", "--rules", "missing.lp"], 2, "--rules: missing.lp: no such file"),
])
def test_a_bad_batch_command_fails_before_any_work(tmp_path, monkeypatch, capsys, argv, status, message):
    monkeypatch.chdir(tmp_path)
    Path("empty").mkdir()
    Path("r.jsonl").write_text('{"input": "a", "ok": true, "response": {}, "seconds": 1}\n')
    out = "r.jsonl" if argv[0] == "EXISTING" else "new.jsonl"
    source = str(CHAIN) if argv[0] == "EXISTING" else "empty"
    code, _, err = _cli(capsys, "batch", source, *argv[1:], "--out", out)
    assert code == status and message in err and not Path("new.jsonl").exists()


def test_rules_are_loaded_after_the_domains(tmp_path):
    """A rule file that forbids the chain's last primitive: the answer moves to the next best (release
    and open tie there, 0.75 each: which of the two the solver's optimum is the rules do not say)."""
    rules = tmp_path / "no_retreat.lp"
    rules.write_text(":- current(retreat, _).\n")
    job = discover([str(CHAIN)]).jobs[0]
    plain = answer(job, Settings())["response"]
    assert plain["current"]["primitive"] == "retreat"
    runner_up = max(a["score"] for a in plain["alternatives"])
    next_best = {a["primitive"] for a in plain["alternatives"] if a["score"] == runner_up}
    assert next_best == {"release", "open"}
    assert answer(job, Settings(rules=(rules,)))["response"]["current"]["primitive"] in next_best


def test_a_rule_error_fails_the_batch_before_any_work(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("bad.lp").write_text("current(x :- holds.\n")
    code, _, err = _cli(capsys, "batch", str(CHAIN), "--rules", "bad.lp", "--out", "r.jsonl")
    assert code == 1 and "bad.lp:1:" in err and not Path("r.jsonl").exists()
