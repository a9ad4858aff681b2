"""The HTTP service through the real app (TestClient): the endpoint table, bad inputs, sessions,
the knowledge base endpoints, and a hot reload while requests are in flight."""

from __future__ import annotations

import copy
import json
import threading

import pytest
from fastapi.testclient import TestClient

from kb import KnowledgeBase
from kb.testing.scenes import pick_and_place
from service.app import create_app
from service.settings import Settings
from tests.conftest import copy_kb
from tests.kb.scenarios import as_gripper
from tests.service.test_cli import CARTOON_PROFILE

TOKEN = "s3cret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def kb_copy(tmp_path_factory):
    return copy_kb(tmp_path_factory.mktemp("kb"))


@pytest.fixture(scope="module")
def client(kb_copy):
    settings = Settings(workers=1, kb_dir=kb_copy, token=TOKEN, max_body_mb=2, max_upload_mb=1, queue_limit=8)
    with TestClient(create_app(settings)) as c:
        yield c


CHAIN = pick_and_place(4)


# ---- the endpoint table -------------------------------------------------------------------------------

ENDPOINTS = [
    ("GET", "/healthz", None, 200, lambda r: r.json() == {"status": "ok"}),
    ("GET", "/readyz", None, 200, lambda r: r.json()["status"] == "ready" and r.json()["kb_version"]),
    ("GET", "/metrics", None, 200, lambda r: "esec_lam_requests_total" in r.text),
    ("GET", "/v1/kb", None, 200, lambda r: "grasp" in r.json()["domains"]["kitchen"]["primitives"]),
    ("GET", "/v1/kb", None, 200, lambda r: r.json()["domains"]["tabletop"]["learned"] == [
        {"file": "domains/tabletop/learned/metaworld.lp", "for": ["gripper"],
         "primitives": sorted(KnowledgeBase.load("tabletop").learned_libraries[0].library.learned)}]
     and r.json()["domains"]["kitchen"]["learned"] == []),
    ("GET", "/v1/schema/esec", None, 200, lambda r: "events" in r.json()["properties"]),
    ("GET", "/openapi.json", None, 200, lambda r: "EventChain" in r.json()["components"]["schemas"]),
    ("POST", "/v1/infer", CHAIN, 200, lambda r: r.json()["current"]["primitive"] == "retreat"),
    ("POST", "/v1/infer?explain=true&horizon=1", CHAIN, 200,
     lambda r: r.json()["explanation"]["proof"]["atom"].startswith("current(retreat")
     and len(r.json()["rollout"]) == 1),
]


@pytest.mark.parametrize(("method", "path", "body", "status", "check"), ENDPOINTS,
                         ids=[f"{m} {p}" for m, p, *_ in ENDPOINTS])
def test_endpoints(client, method, path, body, status, check):
    response = client.request(method, path, json=body)
    assert response.status_code == status, response.text
    assert check(response)
    assert response.headers["x-request-id"]


def test_openapi_shows_the_decision(client):
    """The answers of /v1/infer and of a session's append are typed in the OpenAPI (and the docs page)."""
    spec = client.get("/openapi.json").json()
    schemas = spec["components"]["schemas"]

    def answer(path: str) -> str:
        return spec["paths"][path]["post"]["responses"]["200"]["content"]["application/json"]["schema"]["$ref"]

    assert answer("/v1/infer") == "#/components/schemas/Decision"
    assert answer("/v1/sessions/{sid}/events") == "#/components/schemas/SessionDecision"
    decision = schemas["Decision"]
    required = {"current", "next", "alternatives", "rollout", "rollout_mode", "roles", "segments", "per_event",
                "domain"}
    assert required <= set(decision["required"])
    assert {"explanation", "chain"} <= decision["properties"].keys() - set(decision["required"])
    assert {"text", "proof", "trace", "margin"} <= set(schemas["Explanation"]["required"])
    assert schemas["Effect"]["required"] == ["type", "subject", "object", "value"]
    assert schemas["Relation"]["required"] != schemas["Effect"]["required"]  # esec/1's Relation is kept apart
    docs = client.get("/docs")
    assert docs.status_code == 200 and "/openapi.json" in docs.text


def test_infer_answers_what_its_schema_says(client):
    """The decision of the example chain validates against the models the OpenAPI shows, and
    fields that do not apply are left out rather than null (CONTRACT section 3)."""
    from kb.decision import Decision
    body = client.post("/v1/infer?explain=true", json=CHAIN).json()
    assert Decision.model_validate(body).data() == body
    assert "chain" not in body


def test_request_id_is_echoed(client):
    assert client.get("/healthz", headers={"X-Request-ID": "abc123"}).headers["x-request-id"] == "abc123"


def test_detections_and_video_uploads_answer_with_the_chain(client, tmp_path):
    from perception.formats import write_detections_json
    from perception.scenes import Scene
    from perception.video import write_video
    response = client.post("/v1/infer?horizon=1", json=write_detections_json(Scene().recording()))
    assert response.status_code == 200 and response.json()["chain"]["format"] == "esec/1"
    scene = Scene(320, 240, fps=15)
    video = write_video(tmp_path / "scene.avi", (scene.render(i / scene.fps) for i in range(scene.frame_count)),
                        scene.fps)
    with video.open("rb") as f:
        response = client.post("/v1/infer?horizon=1&hands=false", files={"file": ("scene.avi", f, "video/x-msvideo")},
                               data={"profile": json.dumps(CARTOON_PROFILE)})
    assert response.status_code == 200, response.text
    steps = [s["primitive"] for s in response.json()["segments"] if s["primitive"] != "idle"]
    assert steps[:3] == ["approach", "grasp", "lift"] and response.json()["chain"]["events"][0]["frame"] == 0


# ---- bad input never makes a 500 -------------------------------------------------------------------------


def _bad_chain():
    chain = copy.deepcopy(CHAIN)
    chain["events"][1]["relations"][0]["confidence"] = 1.7
    return chain


BAD = [
    # name, request kwargs, status, fragment of the detail
    ("malformed JSON", {"content": b"{", "headers": {"content-type": "application/json"}}, 422, "not JSON"),
    ("schema violation", {"json": _bad_chain()}, 422, "events[1].relations[0].confidence"),
    ("unknown field", {"json": {**CHAIN, "colour": "red"}}, 422, "colour"),
    ("unknown domain", {"json": {**CHAIN, "domain": "space"}}, 422, "unknown domain 'space'"),
    ("detections without a size", {"json": {"format": "detections/1", "frames": []}}, 422, "width"),
    ("unsupported media", {"content": b"x", "headers": {"content-type": "text/plain"}}, 415, "unsupported media"),
    ("unsupported video type", {"content": b"x", "headers": {"content-type": "video/quicktime"}}, 415,
     "unsupported video type"),
    ("body too large", {"content": b"[" + b"1," * 1_100_000 + b"1]", "headers": {"content-type": "application/json"}},
     413, "exceeds the limit of 2 MB"),
    ("upload too large", {"files": {"file": ("big.mp4", b"\0" * 1_200_000, "video/mp4")}}, 413,
     "exceeds the limit of 1 MB"),
    ("corrupt video", {"files": {"file": ("broken.mp4", b"\0garbage" * 100, "video/mp4")}}, 422,
     "not a decodable video"),
    ("form without a file", {"files": {"other": ("x.txt", b"hello", "text/plain")}}, 422, "no field 'file'"),
    ("horizon out of range", {"json": CHAIN, "params": {"horizon": 99}}, 422, "query.horizon"),
]


@pytest.mark.parametrize(("name", "kwargs", "status", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_a_clear_4xx(client, name, kwargs, status, fragment):
    response = client.post("/v1/infer", **kwargs)
    assert response.status_code == status, response.text
    body = response.json()
    assert fragment in json.dumps(body["detail"]) and body["request_id"] == response.headers["x-request-id"]


def test_solve_over_its_time_limit_is_504(kb_copy):
    with TestClient(create_app(Settings(workers=1, kb_dir=kb_copy, solve_timeout=1e-6, cache_entries=0))) as c:
        # 40 objects: no event's solve can finish before the solver is first waited on
        response = c.post("/v1/infer", json=pick_and_place(40))
    assert response.status_code == 504 and "exceeded the time limit" in response.json()["detail"]


def test_a_full_queue_answers_429_with_retry_after(kb_copy):
    settings = Settings(workers=1, kb_dir=kb_copy, queue_limit=1, cache_entries=0)
    with TestClient(create_app(settings)) as c:
        statuses, lock = [], threading.Lock()

        def call(i):
            chain = copy.deepcopy(pick_and_place(10))
            chain["events"][0]["relations"][0]["confidence"] = 0.5 + i / 100
            r = c.post("/v1/infer", json=chain)
            with lock:
                statuses.append((r.status_code, r.headers.get("retry-after")))

        threads = [threading.Thread(target=call, args=(i,)) for i in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert {s for s, _ in statuses} <= {200, 429} and (429, "1") in statuses and (200, None) in statuses


# ---- sessions ------------------------------------------------------------------------------------------------


def test_a_session_grows_and_answers_the_latest_event(client):
    created = client.post("/v1/sessions", json={"domain": "kitchen", "horizon": 1})
    assert created.status_code == 201
    sid = created.json()["id"]
    first = client.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"][:3]})
    assert first.status_code == 200 and first.json()["current"]["k"] == 2
    bad = client.post(f"/v1/sessions/{sid}/events", json={"events": [{"relations": [{"type": "contact"}]}]})
    assert bad.status_code == 422
    rest = client.post(f"/v1/sessions/{sid}/events", json={"events": CHAIN["events"][3:]})
    assert rest.status_code == 200 and rest.json()["current"]["primitive"] == "retreat"
    state = client.get(f"/v1/sessions/{sid}").json()
    assert len(state["chain"]["events"]) == 7  # the rejected append left nothing behind
    assert [s["primitive"] for s in state["segments"]] == \
        ["approach", "grasp", "lift", "move", "place", "release", "retreat"]
    assert client.delete(f"/v1/sessions/{sid}").status_code == 204
    assert client.get(f"/v1/sessions/{sid}").status_code == 404


def test_a_grippers_session_names_the_learned_library_that_decides_it(client):
    gripper = as_gripper(CHAIN)["objects"]
    answers = {}
    for name, objects in (("hand", CHAIN["objects"]), ("gripper", gripper)):
        sid = client.post("/v1/sessions", json={"domain": "tabletop", "horizon": 1}).json()["id"]
        answers[name] = client.post(f"/v1/sessions/{sid}/events", json={"objects": objects, "events": CHAIN["events"]})
        assert answers[name].status_code == 200
    assert answers["gripper"].json()["library"] == "domains/tabletop/learned/metaworld.lp"
    assert "library" not in answers["hand"].json()


def test_sessions_are_bounded_and_validated(kb_copy):
    with TestClient(create_app(Settings(workers=1, kb_dir=kb_copy, max_sessions=1, max_session_events=2))) as c:
        assert c.post("/v1/sessions", json={"domain": "space"}).status_code == 422
        sid = c.post("/v1/sessions", json={}).json()["id"]
        assert c.post("/v1/sessions", json={}).status_code == 429
        too_long = c.post(f"/v1/sessions/{sid}/events", json={"objects": CHAIN["objects"], "events": CHAIN["events"]})
        assert too_long.status_code == 422 and "at most 2 events" in too_long.text


# ---- the knowledge base ----------------------------------------------------------------------------------------


def test_kb_check_reports_file_line_column(client):
    ok = client.post("/v1/kb/check", json={"files": {"extra.lp": "pressable_thing(X) :- object(X)."}})
    assert ok.status_code == 200 and ok.json()["ok"]
    bad = client.post("/v1/kb/check", json={"files": {"broken.lp": "foo(X :- bar."}}).json()
    assert not bad["ok"] and bad["diagnostics"][0]["file"] == "broken.lp" and bad["diagnostics"][0]["line"] == 1
    script = client.post("/v1/kb/check", json={"files": {"s.lp": "#script (python)\nimport os\n#end."}}).json()
    assert not script["ok"] and "#script" in json.dumps(script["diagnostics"])


def test_kb_changes_need_the_token(client):
    body = {"files": {"x.lp": "% nothing\n"}}
    assert client.put("/v1/kb/domains/extra", json=body).status_code == 401
    assert client.put("/v1/kb/domains/extra", json=body, headers={"Authorization": "Bearer nope"}).status_code == 401
    assert client.post("/v1/kb/reload").status_code == 401


def test_mutation_is_disabled_without_a_configured_token(kb_copy):
    with TestClient(create_app(Settings(workers=1, kb_dir=kb_copy, token=None))) as c:
        assert c.post("/v1/kb/reload", headers=AUTH).status_code == 403


GRAB = """% grab: grasp by another name; an exact tie goes to the first name (grab < grasp)
signature(grab, manipulator, patient).
pre(grab,  contact, 1, 2, n).
pre(grab,  dsr,     1, 2, getting_close).
post(grab, contact, 1, 2, t).
post(grab, dsr,     1, 2, halting_together).
cue(grab, 2, graspable).
"""


def test_a_failed_install_keeps_the_previous_kb(client, kb_copy):
    before = client.get("/readyz").json()["kb_version"]
    files = sorted(p.name for p in (kb_copy / "domains" / "tabletop").glob("*.lp"))
    bad = client.put("/v1/kb/domains/tabletop", json={"files": {"bad.lp": "foo(."}}, headers=AUTH)
    assert bad.status_code == 422 and "bad.lp:1" in bad.text
    assert client.get("/readyz").json()["kb_version"] == before
    assert sorted(p.name for p in (kb_copy / "domains" / "tabletop").glob("*.lp")) == files


def test_hot_reload_under_load_answers_from_one_kb_or_the_other(client, kb_copy):
    """Requests keep coming while a domain is installed: none fails, and each answer is wholly the
    old KB's (grasp) or the new one's (grab), as its X-KB-Version says."""
    grasp = {"format": "esec/1", "domain": "assembly", "objects": CHAIN["objects"][:2],
             "events": [{"k": k, "relations": [r for r in CHAIN["events"][k]["relations"]
                                               if {r["subject"], r["object"]} == {"hand", "cup"}]} for k in (0, 1)]}
    old = client.get("/readyz").json()["kb_version"]
    seen, errors, stop = [], [], threading.Event()

    def load(i):
        n = 0
        while not stop.is_set():
            body = copy.deepcopy(grasp)
            body["events"][1]["relations"][0]["confidence"] = round(0.9 + (i * 1000 + n) % 97 / 1000, 3)
            r = client.post("/v1/infer?horizon=1", json=body)
            n += 1
            if r.status_code != 200:
                errors.append((r.status_code, r.text))
            else:
                seen.append((r.headers["x-kb-version"], r.json()["per_event"][1]["current"]["primitive"]))

    threads = [threading.Thread(target=load, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    files = {p.name: p.read_text() for p in (kb_copy / "domains" / "assembly").glob("*.lp")}
    installed = client.put("/v1/kb/domains/assembly", json={"files": {**files, "grab.lp": GRAB}}, headers=AUTH)
    threading.Event().wait(1.5)
    stop.set()
    for t in threads:
        t.join()
    assert installed.status_code == 200, installed.text
    new = installed.json()["version"]
    assert not errors, errors[:3]
    assert {v for v, _ in seen} <= {old, new} and new != old
    assert all(p == ("grasp" if v == old else "grab") for v, p in seen), sorted(set(seen))
    assert any(v == new for v, _ in seen)


def test_a_session_fed_frames_of_detections(client):
    from perception.formats import write_detections_json
    from perception.scenes import Scene
    document = write_detections_json(Scene().recording())
    size = {k: document[k] for k in ("width", "height", "fps")}
    sid = client.post("/v1/sessions", json={"horizon": 1}).json()["id"]
    frames = document["frames"]
    half = len(frames) // 2
    first = client.post(f"/v1/sessions/{sid}/events", json={**size, "frames": frames[:half]})
    assert first.status_code == 200, first.text
    mixed = client.post(f"/v1/sessions/{sid}/events", json={"events": [{"relations": []}]})
    assert mixed.status_code == 422 and "fed detections" in mixed.text
    second = client.post(f"/v1/sessions/{sid}/events", json={"frames": frames[half:]})
    assert second.status_code == 200
    state = client.get(f"/v1/sessions/{sid}").json()
    assert state["chain"]["format"] == "esec/1" and len(state["per_event"]) == len(state["chain"]["events"])
    steps = [s["primitive"] for s in state["segments"] if s["primitive"] != "idle"]
    assert steps == ["approach", "grasp", "lift", "move", "place", "release", "retreat"]
