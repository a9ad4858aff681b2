"""What a stranger's input, a retry and an offline site do to the service (through the real app)."""

from __future__ import annotations

import json
import shutil
import threading
import time

import pytest
from fastapi.testclient import TestClient

from kb.errors import KnowledgeBaseError
from kb.testing.scenes import pick_and_place
from service.app import create_app
from service.settings import Settings
from tests.conftest import REPO, copy_kb

TOKEN = "s3cret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
CHAIN = pick_and_place(4)


@pytest.fixture(scope="module")
def kb_copy(tmp_path_factory):
    return copy_kb(tmp_path_factory.mktemp("kb"))


@pytest.fixture(scope="module")
def client(kb_copy):
    settings = Settings(workers=1, kb_dir=kb_copy, token=TOKEN, max_body_mb=2, max_upload_mb=1, solve_timeout=4)
    with TestClient(create_app(settings)) as c:
        yield c


def _is_error(response, status: int) -> dict:
    assert response.status_code == status, response.text
    body = response.json()
    assert body["request_id"] and body["request_id"] == response.headers["x-request-id"], body
    return body


# ---- rule text --------------------------------------------------------------------------------------------


def test_an_unsafe_variable_is_a_located_finding_not_a_500(client):
    checked = client.post("/v1/kb/check", json={"files": {"x.lp": "p(X) :- not q(X)."}})
    assert checked.status_code == 200, checked.text
    assert not checked.json()["ok"]
    first = checked.json()["diagnostics"][0]
    assert (first["file"], first["line"], first["column"]) == ("x.lp", 1, 1) and "unsafe" in first["message"]
    installed = client.put("/v1/kb/domains/mine", json={"files": {"x.lp": "p(X) :- not q(X)."}}, headers=AUTH)
    detail = _is_error(installed, 422)["detail"]
    assert detail[0]["loc"] == "x.lp:1:1" and detail[0]["type"] == "rule" and "unsafe" in detail[0]["msg"]
    assert "esec-lam" not in installed.text and "/tmp" not in installed.text  # no server path


@pytest.mark.parametrize("target", ["/etc/hostname", "/nonexistent.lp"])
def test_include_is_refused_and_reads_nothing(client, target):
    checked = client.post("/v1/kb/check", json={"files": {"x.lp": f'#include "{target}".\n'}}).json()
    assert not checked["ok"] and checked["diagnostics"][0]["message"].startswith("#include is refused")
    assert "hostname" not in {d["file"] for d in checked["diagnostics"]}
    assert not any("could not be opened" in d["message"] for d in checked["diagnostics"])


def test_a_runaway_check_is_stopped_within_its_time_and_the_server_answers_meanwhile(client):
    runaway = {"files": {"x.lp": "p(X) :- X = 1..200000000. q(X) :- p(X)."}}
    answer, health = {}, []

    def check():
        start = time.monotonic()
        answer["response"] = client.post("/v1/kb/check", json=runaway)
        answer["seconds"] = time.monotonic() - start

    thread = threading.Thread(target=check)
    thread.start()
    time.sleep(0.5)
    while thread.is_alive():
        start = time.monotonic()
        health.append((client.get("/healthz").status_code, time.monotonic() - start))
        time.sleep(0.2)
    thread.join()
    detail = _is_error(answer["response"], 422)["detail"]
    assert "ran past 4 s" in detail and answer["seconds"] < 4 + 1, answer
    assert health and all(s == 200 and t < 0.5 for s, t in health), health


def test_a_runaway_draft_check_is_stopped_in_the_child_not_the_server(client):
    runaway = {"domain": "kitchen", "files": {"x.lp": "p(X) :- X = 1..200000000. q(X) :- p(X)."}}
    start = time.monotonic()
    answer = client.post("/v1/kb/drafts/check", json=runaway)
    assert "ran past 4 s" in _is_error(answer, 422)["detail"] and time.monotonic() - start < 4 + 1
    drafted = client.post("/v1/kb/drafts/infer", json={**runaway, "input": CHAIN})
    assert "ran past 4 s" in _is_error(drafted, 422)["detail"]


def test_a_check_over_its_memory_cap_is_a_422(kb_copy):
    settings = Settings(workers=1, kb_dir=kb_copy, solve_timeout=30, rule_check_mb=300)
    with TestClient(create_app(settings)) as c:
        response = c.post("/v1/kb/check", json={"files": {"x.lp": "p(X) :- X = 1..200000000. q(X) :- p(X)."}})
    assert "cap of 300 MB" in _is_error(response, 422)["detail"]


def test_an_install_names_its_files_not_the_server_folder(client, kb_copy):
    response = client.put("/v1/kb/domains/mine", json={"files": {"x.lp": "foo(."}}, headers=AUTH)
    detail = _is_error(response, 422)["detail"]
    assert detail[0]["loc"].startswith("x.lp:1:") and "mine-" not in response.text and str(kb_copy) not in response.text
    assert not (kb_copy / "domains" / "mine").exists() and not list((kb_copy / "domains").glob(".mine*"))


# ---- start-up ----------------------------------------------------------------------------------------------


def test_an_empty_kb_folder_is_a_clear_start_up_error(tmp_path):
    from service.state import require_kb
    with pytest.raises(KnowledgeBaseError, match=r"no rules/\*\.lp and no domains/\*/\*\.lp.*must hold rules/\*\.lp"):
        require_kb(tmp_path)
    with pytest.raises(KnowledgeBaseError, match="not a knowledge base"), \
            TestClient(create_app(Settings(workers=1, kb_dir=tmp_path))):
        pass


def test_serve_on_an_empty_kb_folder_exits_naming_what_it_must_hold(tmp_path, capsys):
    from service.cli import main
    assert main(["--kb", str(tmp_path), "serve", "--port", "1"]) == 1
    err = capsys.readouterr().err
    assert "must hold rules/*.lp" in err and "domains/<name>/*.lp" in err and "Traceback" not in err


# ---- sessions: retries and gaps ------------------------------------------------------------------------------


def _session(client) -> str:
    return client.post("/v1/sessions", json={"horizon": 1}).json()["id"]


def test_a_retried_append_is_idempotent(client):
    sid = _session(client)
    first = client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:3]})
    assert first.status_code == 200, first.text
    again = client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:3]})
    assert again.status_code == 200, again.text
    assert again.json() == first.json()
    later = client.post(f"/v1/sessions/{sid}/events", json={"events": CHAIN["events"][2:4]})  # k=2 again, then 3
    assert later.status_code == 200 and later.json()["current"]["k"] == 3 and later.json()["events"] == 4
    chain = client.get(f"/v1/sessions/{sid}").json()["chain"]
    assert [e["k"] for e in chain["events"]] == [0, 1, 2, 3]


def test_a_different_event_under_a_stored_k_is_a_409(client):
    sid = _session(client)
    client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:2]})
    changed = json.loads(json.dumps(CHAIN["events"][1]))
    changed["relations"][0]["confidence"] = 0.11
    body = _is_error(client.post(f"/v1/sessions/{sid}/events", json={"events": [changed]}), 409)
    assert "events[0]: event k=1 is already in the session" in body["detail"]
    assert len(client.get(f"/v1/sessions/{sid}").json()["chain"]["events"]) == 2


def test_a_gap_in_k_is_a_422_and_changes_nothing(client):
    sid = _session(client)
    client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:2]})
    far = {**CHAIN["events"][2], "k": 20}
    detail = _is_error(client.post(f"/v1/sessions/{sid}/events", json={"events": [far]}), 422)["detail"]
    assert detail[0]["loc"] == "events[0].k" and "expected k=2" in detail[0]["msg"]
    skipping = [CHAIN["events"][2], {**CHAIN["events"][3], "k": 4}]
    detail = _is_error(client.post(f"/v1/sessions/{sid}/events", json={"events": skipping}), 422)["detail"]
    assert detail[0]["loc"] == "events[1].k" and "expected k=3" in detail[0]["msg"]
    assert len(client.get(f"/v1/sessions/{sid}").json()["chain"]["events"]) == 2


def test_a_bad_event_is_located_by_its_index_in_the_request(client):
    sid = _session(client)
    client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:3]})
    bad = json.loads(json.dumps(CHAIN["events"][4]))
    bad["relations"][0]["confidence"] = 1.7
    response = client.post(f"/v1/sessions/{sid}/events", json={"events": [CHAIN["events"][3], bad]})
    detail = _is_error(response, 422)["detail"]
    assert detail[0]["loc"].startswith("events[1].relations[0].confidence"), detail


# ---- error messages ---------------------------------------------------------------------------------------------


def test_a_corrupt_upload_is_located_at_the_form_field(client):
    response = client.post("/v1/infer", files={"file": ("broken.mp4", b"\0garbage" * 100, "video/mp4")})
    detail = _is_error(response, 422)["detail"]
    assert detail[0]["loc"] == "file" and "/tmp" not in response.text and "esec-lam-upload" not in response.text


@pytest.mark.parametrize(("method", "path", "status"), [("GET", "/nowhere", 404), ("DELETE", "/healthz", 405),
                                                        ("GET", "/v1/sessions/none", 404)])
def test_router_errors_carry_the_request_id(client, method, path, status):
    _is_error(client.request(method, path), status)


def test_kb_bodies_are_held_to_the_body_limit(client):
    huge = {"files": {f"f{i}.lp": "% " + "x" * 900_000 for i in range(3)}}
    assert "exceeds the limit of 2 MB" in _is_error(client.post("/v1/kb/check", json=huge), 413)["detail"]


# ---- the OpenAPI document says what is sent -------------------------------------------------------------------


def test_openapi_documents_the_answers_as_sent(client):
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]
    append = paths["/v1/sessions/{sid}/events"]["post"]
    body = append["requestBody"]["content"]["application/json"]["schema"]
    assert {"events", "objects", "frames"} <= set(body["properties"])
    assert {"404", "409", "413", "422", "429", "504"} <= set(append["responses"])
    assert {"413", "415", "422", "429", "504"} <= set(paths["/v1/infer"]["post"]["responses"])
    assert {"401", "403", "422"} <= set(paths["/v1/kb/domains/{name}"]["put"]["responses"])
    error = schema["components"]["schemas"]["Problem"]
    assert error["properties"]["loc"]["type"] == "string" and "type" in error["required"]
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    for path, operations in paths.items():
        for method, operation in operations.items():
            if "422" in operation["responses"]:
                ref = operation["responses"]["422"]["content"]["application/json"]["schema"]["$ref"]
                assert ref.endswith("/ErrorBody"), (method, path)
    sent = _is_error(client.post("/v1/infer", params={"horizon": 99}, json=CHAIN), 422)["detail"][0]
    assert isinstance(sent["loc"], str) and sent["type"] and sent["msg"]


def test_docs_are_served_from_the_package(client):
    page = client.get("/docs")
    assert page.status_code == 200 and "cdn" not in page.text.lower() and "http://" not in page.text.replace(
        "http://www.w3.org", "")
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
        assert f"/docs/assets/{asset}" in page.text
        fetched = client.get(f"/docs/assets/{asset}")
        assert fetched.status_code == 200 and len(fetched.content) > 100_000


# ---- where installed domains go ---------------------------------------------------------------------------


def test_installed_domains_go_to_the_data_directory_not_the_package(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    bundled = sorted(p.name for p in (REPO / "kb" / "domains").iterdir())
    grab = "signature(grab, manipulator, patient).\npre(grab, contact, 1, 2, n).\npost(grab, contact, 1, 2, t).\n"
    with TestClient(create_app(Settings(workers=1, token=TOKEN))) as c:
        assert "kitchen" in c.get("/v1/kb").json()["domains"]
        installed = c.put("/v1/kb/domains/mine", json={"files": {"grab.lp": grab}}, headers=AUTH)
        assert installed.status_code == 200, installed.text
        replaced = c.put("/v1/kb/domains/tabletop", json={"files": {"grab.lp": grab}}, headers=AUTH)
        assert replaced.status_code == 200, replaced.text
    data = tmp_path / "esec-lam" / "kb" / "domains"
    assert (data / "mine" / "grab.lp").read_text() == grab and not (data / "mine").is_symlink()
    assert sorted(p.name for p in (data / "tabletop").iterdir()) == ["grab.lp"]
    assert (data / "kitchen").is_symlink() and not [p for p in data.iterdir() if p.name.startswith(".")]
    assert sorted(p.name for p in (REPO / "kb" / "domains").iterdir()) == bundled
    assert (REPO / "kb" / "domains" / "tabletop" / "primitives.lp").is_file()


# ---- the CLI and the service decide a video the same ------------------------------------------------------


def test_cli_and_http_decide_the_same_video_the_same(client, tmp_path, capsys):
    from service.cli import main
    from service.pipeline import example_clip, example_profile
    clip = tmp_path / "pick_and_place.mp4"
    shutil.copy(example_clip(), clip)
    shutil.copy(example_profile(), tmp_path / "pick_and_place.profile.json")  # beside it: not read by either
    for profile in (None, example_profile()):
        argv = ["infer", str(clip), "--json", "--no-hands", "--no-explain", "--horizon", "1"]
        assert main(argv + (["--profile", str(profile)] if profile else [])) == 0
        by_cli = json.loads(capsys.readouterr().out)
        with clip.open("rb") as f:
            form = {"profile": profile.read_text()} if profile else {}
            by_http = client.post("/v1/infer", params={"hands": "false", "horizon": 1},
                                  files={"file": ("clip.mp4", f, "video/mp4")}, data=form)
        assert by_http.status_code == 200, by_http.text
        assert by_http.json()["segments"] == by_cli["segments"] and by_http.json()["current"] == by_cli["current"]


FORMATS = [({}, "body", 'an esec/1 event chain ({"format": "esec/1"'),
           ({"format": "esec/2", "events": []}, "format", 'expected "esec/1" (an event chain) or "detections/1"'),
           ([], "body", "an empty list; send an esec/1 event chain"),
           (7, "body", "a JSON int; send an esec/1 event chain")]


@pytest.mark.parametrize(("body", "loc", "fragment"), FORMATS, ids=["{}", "esec/2", "[]", "7"])
def test_format_errors_point_the_right_way(client, body, loc, fragment):
    detail = _is_error(client.post("/v1/infer", json=body), 422)["detail"]
    assert detail[0]["loc"] == loc and fragment in detail[0]["msg"], detail
    assert "width=" not in detail[0]["msg"] and "expected detections/1," not in detail[0]["msg"]


def test_rules_that_ground_without_bound_on_a_request_cannot_hold_a_worker(kb_copy, tmp_path):
    """The check grounds what depends on no request; a rule over a request's objects grounds only when
    a decision does: past ESEC_LAM_TASK_TIMEOUT its worker is killed, the answer is 504, the pool replaced."""
    root = tmp_path / "kb"
    shutil.copytree(kb_copy, root)
    runaway = {"files": {"x.lp": "big(X, N) :- object(X), N = 1..200000000.\n"}}
    settings = Settings(workers=1, kb_dir=root, token=TOKEN, solve_timeout=30, task_timeout=10, cache_entries=0)
    with TestClient(create_app(settings)) as c:
        installed = c.put("/v1/kb/domains/runaway", json=runaway, headers=AUTH)
        assert installed.status_code == 200, installed.text
        start = time.monotonic()
        stuck = c.post("/v1/infer", params={"domain": "runaway", "horizon": 1}, json=pick_and_place(3))
        assert "ESEC_LAM_TASK_TIMEOUT" in _is_error(stuck, 504)["detail"] and time.monotonic() - start < 10 + 3
        assert c.get("/readyz").status_code in (200, 503)  # 503 while the new pool starts
        assert c.post("/v1/infer", params={"horizon": 1}, json=pick_and_place(3)).status_code == 200
        assert c.get("/readyz").status_code == 200


def test_rules_with_no_answer_for_a_request_are_a_422_naming_the_domain(client):
    """An installed domain whose constraint rejects every answer once a request's objects are there:
    the rules chosen are at fault, not the server (and not a 500)."""
    installed = client.put("/v1/kb/domains/nothing", json={"files": {"x.lp": ":- object(_).\n"}}, headers=AUTH)
    assert installed.status_code == 200, installed.text
    detail = _is_error(client.post("/v1/infer", params={"domain": "nothing", "horizon": 1},
                                   json=pick_and_place(3)), 422)["detail"]
    assert detail[0]["loc"] == "domain" and "'nothing'" in detail[0]["msg"] and "no answer" in detail[0]["msg"]
