"""The rule editor's endpoints through the real app: rule files read back, a domain's library,
draft rules checked and decided without being installed."""

from __future__ import annotations

import json
import shutil

import pytest
from fastapi.testclient import TestClient

from kb.knowledge import DEFAULT_ROOT, domain_files
from kb.testing.scenes import pick_and_place
from service.app import create_app
from service.drafts import draft_files
from service.settings import Settings
from tests.conftest import copy_kb


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(Settings(workers=1))) as c:
        yield c


def test_a_draft_replaces_installed_files_in_place_and_adds_new_ones_last(tmp_path):
    order, names = draft_files(DEFAULT_ROOT, "kitchen", {"rules/decide.lp": "% edited", "mine.lp": "% new"}, tmp_path)
    installed = domain_files("kitchen", DEFAULT_ROOT)
    assert len(order) == len(installed) + 1 and order[-1].read_text() == "% new"
    at = [p.name for p in installed].index("decide.lp")
    assert order[at].read_text() == "% edited" and order[at].parent == tmp_path
    assert sorted(names.values()) == ["mine.lp", "rules/decide.lp"]


def test_rule_files_are_read_back_and_nothing_else(client):
    response = client.get("/v1/kb/files/rules/decide.lp")
    assert response.status_code == 200 and response.text == (DEFAULT_ROOT / "rules" / "decide.lp").read_text()
    assert client.get("/v1/kb/files/domains/kitchen/priors.lp").status_code == 200
    for path in ("rules/../../pyproject.toml", "../service/settings.py", "rules/nope.lp", "domains/kitchen"):
        response = client.get(f"/v1/kb/files/{path}")
        assert response.status_code == 404, path


def test_a_domains_library(client):
    body = client.get("/v1/kb/domains/kitchen/library").json()
    assert body["templates"]["grasp"] == "the {r1} {a1} grasps {a2}"
    assert body["constants"]["tau_feas"] == 600 and body["priors"] and body["cues"]
    assert client.get("/v1/kb/domains/space/library").status_code == 404


def test_a_learned_librarys_priors_read_in_permille(tmp_path):
    """A learned file states psi as 1000 ln psi; the library route shows every domain's in permille."""
    root = copy_kb(tmp_path)
    learned = DEFAULT_ROOT / "domains" / "tabletop" / "learned" / "metaworld.lp"
    shutil.copy(learned, root / "domains" / "tabletop" / "learned.lp")
    with TestClient(create_app(Settings(workers=1, kb_dir=root))) as c:
        learned = c.get("/v1/kb/domains/tabletop/library").json()["priors"]
        hand = c.get("/v1/kb/domains/kitchen/library").json()["priors"]
    for priors in (learned, hand):  # each row a distribution over what comes after
        assert priors and all(0 <= p["permille"] <= 1000 for p in priors)
        after: dict[str, int] = {}
        for p in priors:
            after[p["after"]] = after.get(p["after"], 0) + p["permille"]
        assert all(total == pytest.approx(1000, abs=20) for total in after.values())


@pytest.mark.parametrize(("files", "where"), [
    ({"rules/decide.lp": "a :- b(."}, "rules/decide.lp:1:"),
    ({"mine.lp": "ok.\nfoo(X) :- bar(X."}, "mine.lp:2:"),
])
def test_broken_draft_rules_are_located_as_the_client_named_them(client, files, where):
    checked = client.post("/v1/kb/drafts/check", json={"domain": "kitchen", "files": files}).json()
    assert not checked["ok"]
    d = checked["diagnostics"][0]
    assert f"{d['file']}:{d['line']}:".startswith(where)
    decided = client.post("/v1/kb/drafts/infer", json={"files": files, "input": pick_and_place(3)})
    assert decided.status_code == 422 and decided.json()["detail"][0]["loc"].startswith(where)


def test_draft_rules_without_an_answer_are_a_422_naming_them(client):
    decided = client.post("/v1/kb/drafts/infer", json={"files": {"mine.lp": ":- ."}, "input": pick_and_place(3)})
    assert decided.status_code == 422, decided.text
    problem = decided.json()["detail"][0]
    assert problem["loc"].startswith("mine.lp") and "unsatisfiable" in problem["msg"] and problem["type"] == "rule"


def test_draft_diagnostics_name_no_server_path(client):
    checked = client.post("/v1/kb/drafts/check", json={"files": {"mine.lp": "#const a = 1. #const a = 2. p(a)."}})
    d = checked.json()["diagnostics"][0]
    assert d["file"] == "mine.lp" and "redefinition of constant" in d["message"], d
    assert "mine.lp:1:1-14" in d["message"] and "/tmp" not in checked.text and "esec-lam-" not in checked.text


def test_an_installed_file_sent_back_unchanged_checks_clean(client):
    text = (DEFAULT_ROOT / "rules" / "interface.lp").read_text()  # its #const lines would clash if added
    checked = client.post("/v1/kb/drafts/check", json={"domain": "kitchen", "files": {"rules/interface.lp": text}})
    assert checked.status_code == 200 and checked.json()["ok"]


@pytest.mark.parametrize(("files", "message"), [
    ({"../x.lp": "a."}, "String should match pattern"),
    ({"x.lp": '#include "/etc/passwd".'}, "#include is refused"),
    ({"domains/assembly/primitives.lp": "a."}, "no such installed file of the core or domain 'kitchen'"),
    ({"x.lp": "a. % \ud800"}, "valid string"),  # pydantic refuses a lone surrogate
])
def test_draft_files_are_validated(client, files, message):
    for path, body in (("/v1/kb/drafts/check", {"files": files}),
                       ("/v1/kb/drafts/infer", {"files": files, "input": pick_and_place(3)})):
        response = client.post(path, content=json.dumps(body),  # ASCII: a lone surrogate as an escape
                               headers={"content-type": "application/json"})
        assert response.status_code == 422 and message in response.text, path
