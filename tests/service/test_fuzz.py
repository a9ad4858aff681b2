"""Fuzzing a real server on 127.0.0.1: schemathesis over the whole OpenAPI document (every
operation, and the sessions' links as a state machine) and hypothesis-generated rule texts thrown
at kb check and install. Every answer must come (no hang), none may be a 500, and every 4xx is
JSON carrying the request id.

Sized for CI by default (about two minutes on two cores); ``ESEC_LAM_FUZZ=full`` runs the aims'
size (>= 2,000 schemathesis cases, >= 500 rule files) and prints the counts.
"""

from __future__ import annotations

import os
import string
from collections import Counter

import httpx
import pytest
import requests
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kb.testing.scenes import pick_and_place
from tests.conftest import copy_kb
from tests.service.serving import serve

FULL = os.environ.get("ESEC_LAM_FUZZ") == "full"
EXAMPLES = 320 if FULL else 12          # per operation (hypothesis stops early where an input space is small)
STATEFUL = 60 if FULL else 6            # session scenarios (each several calls)
RULE_CHECKS = 500 if FULL else 10
RULE_INSTALLS = 40 if FULL else 2
TOKEN = "fuzz-token"
SOLVE_TIMEOUT = 8
TASK_TIMEOUT = 40
TRANSIENT = {503, 504}  # documented: a worker restarted / a solve over its time limit
#: a client's patience: an answer may wait behind a task that holds the one worker up to TASK_TIMEOUT (then killed
#: and the pool replaced), on a machine shared with other jobs; no answer within it is a hang
PATIENCE = TASK_TIMEOUT + 60


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    root = copy_kb(folder)
    with serve(folder, workers=1, kb_dir=root, token=TOKEN, solve_timeout=SOLVE_TIMEOUT, task_timeout=TASK_TIMEOUT,
               queue_limit=64, ready_within=300) as running:  # a slow start on a shared machine is load
        yield running
        print(f"\nserver log tail:\n{running.tail(1500)}" if running.process.poll() is not None else "")


def problems(response, what: str) -> list[str]:
    """What is wrong with an answer: a server error, a 4xx without a JSON body and request id, or a server
    folder named (the temporary folders of checks, drafts and uploads)."""
    status = response.status_code
    if any(folder in response.text for folder in ("esec-lam-check-", "esec-lam-draft-", "esec-lam-upload")):
        return [f"{what}: {status} names a server folder: {response.text[:300]}"]
    if status >= 500 and status not in TRANSIENT:
        return [f"{what}: {status} {response.text[:300]}"]
    if 400 <= status < 500 or status in TRANSIENT:
        try:
            body = response.json()
        except ValueError:
            return [f"{what}: {status} is not JSON: {response.text[:200]}"]
        header = response.headers.get("x-request-id")  # schemathesis's responses hold lists of values
        header = header[0] if isinstance(header, list) and len(header) == 1 else header
        if not isinstance(body, dict) or not body.get("request_id") or body["request_id"] != header:
            return [f"{what}: {status} without the request id: {response.text[:200]}"]
    return []


def test_every_operation_answers_every_generated_input(server):
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    failures: list[str] = []
    statuses: Counter = Counter()
    operations = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        operations += 1

        @given(case=operation.as_strategy())
        @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        def call(case):
            try:
                response = case.call(timeout=PATIENCE)
            except requests.Timeout:  # recorded, not raised: hypothesis would retry it as a flaky failure
                failures.append(f"{case.method} {case.formatted_path} hung: {case.as_curl_command()}")
                statuses["hang"] += 1
                return
            statuses[response.status_code] += 1
            failures.extend(problems(response, f"{case.method} {case.formatted_path}"))

        call()
    print(f"\nschemathesis: {sum(statuses.values())} cases over {operations} operations, statuses {dict(statuses)}")
    assert operations >= 13
    assert not failures, failures[:5]
    assert server.process.poll() is None and httpx.get(f"{server.url}/readyz", timeout=5).status_code == 200


def test_session_scenarios_follow_the_links(server):
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    seen: Counter = Counter()
    failures: list[str] = []

    class Sessions(schema.as_state_machine()):
        def get_call_kwargs(self, case):
            return {"timeout": PATIENCE}

        def validate_response(self, response, case, **kwargs):
            seen[(case.method, case.operation.path, response.status_code)] += 1
            failures.extend(problems(response, f"{case.method} {case.formatted_path}"))

    Sessions.run(settings=settings(max_examples=STATEFUL, stateful_step_count=6, deadline=None, database=None,
                                   suppress_health_check=list(HealthCheck)))
    print(f"\nstateful: {sum(seen.values())} calls, {len(seen)} (operation, status) pairs")
    assert not failures, failures[:5]
    linked = {path for _, path, status in seen if path.startswith("/v1/sessions/{sid}") and status < 400}
    assert linked, sorted(seen)  # a session made by one call was used by a later one


# ---- rule texts ------------------------------------------------------------------------------------------

PREDICATES = ["p", "q", "r", "pre", "post", "signature", "rel", "holds", "object", "category", "candidate",
              "current", "next", "cue", "prior", "template", "affords_category", "role_category", "choose", "k"]
CONSTANTS = ["a", "hand", "cup", "contact", "ssr", "dsr", "t", "n", "on", "getting_close", "grasp", "tau_feas",
             "manipulator", "patient", "i", "h"]
numbers = st.one_of(st.integers(-5, 20), st.sampled_from([1000, 2**31 - 1, 10**9])).map(str)
leaf = st.one_of(st.sampled_from(["X", "Y", "Z", "_"]), st.sampled_from(CONSTANTS), numbers,
                 st.text(string.ascii_letters + " {}", max_size=8).map(lambda s: f'"{s}"'))
term = st.recursive(leaf, lambda t: st.one_of(
    st.builds(lambda a, b: f"{a}..{b}", numbers, numbers),
    st.builds(lambda a, o, b: f"{a}{o}{b}", t, st.sampled_from(["+", "-", "*", "/", "\\", "**"]), t),
    st.builds(lambda n, a: f"{n}({','.join(a)})", st.sampled_from(PREDICATES), st.lists(t, min_size=1, max_size=3)),
    st.builds(lambda a: f"({';'.join(a)})", st.lists(t, min_size=2, max_size=3))), max_leaves=6)
atom = st.builds(lambda n, a: f"{n}({','.join(a)})" if a else n, st.sampled_from(PREDICATES),
                 st.lists(term, max_size=5))
literal = st.one_of(atom, atom.map("not {}".format), atom.map("not not {}".format),
                    st.builds(lambda a, o, b: f"{a}{o}{b}", term, st.sampled_from(["=", "!=", "<", ">=", "=="]), term),
                    st.builds(lambda f, h, b: f"{f}{{ {h} : {b} }} > 2", st.sampled_from(["#count", "#sum", "#max"]),
                              term, atom))
body = st.lists(literal, max_size=4).map(", ".join)
statement = st.one_of(
    st.builds(lambda h, b: f"{h} :- {b}." if b else f"{h}.", atom, body),
    st.builds(lambda b: f":- {b}.", body),
    st.builds(lambda h, c, b: f"{{ {h} : {c} }} :- {b}.", atom, atom, body),
    st.builds(lambda b, w: f":~ {b}. [{w}@1, X]", body, numbers),
    st.builds(lambda n, v: f"#const {n} = {v}.", st.sampled_from(CONSTANTS), numbers),
    st.builds(lambda n, a: f"#show {n}/{a}.", st.sampled_from(PREDICATES), st.integers(0, 5)),
    st.sampled_from(["#program step(i, h).", "#program carry(i).", "#program base.", "#program other(x).",
                     "#external p(1).", '#script (python)\nimport os\n#end.', '#include "/etc/hostname".',
                     "#include <incmode>.", "p(X) :- X = 1..200000000. q(X) :- p(X).", "%* open comment",
                     "% comment é", "ü(x).", "#minimize { 1,X : p(X) }.", "#heuristic p. [1, level]"]),
)
rule_file = st.one_of(st.lists(statement, min_size=1, max_size=8).map("\n".join), st.text(max_size=120))


def test_generated_rule_texts_never_make_a_server_error(server):
    failures: list[str] = []
    outcome: Counter = Counter()
    installs = {"n": 0, "drafts": 0}

    def post(what: str, text: str, url: str, **kwargs) -> httpx.Response | None:
        try:
            answer = httpx.post(url, timeout=PATIENCE, **kwargs)
        except httpx.TimeoutException:
            failures.append(f"{what} hung: {text!r}")
            outcome[f"{what} hang"] += 1
            return None
        failures.extend(problems(answer, f"{what} {text!r}"))
        outcome[f"{what} {answer.status_code}"] += 1
        return answer

    @given(text=rule_file, domain=st.sampled_from([None, None, None, "tabletop"]), install=st.booleans(),
           draft=st.booleans())
    @settings(max_examples=RULE_CHECKS, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    def thrown(text, domain, install, draft):
        outcome["rule files"] += 1
        body = {"files": {"fuzz.lp": text}, **({"domain": domain} if domain else {})}
        checked = post("check", text, f"{server.url}/v1/kb/check", json=body)
        if checked is not None and checked.status_code == 200 and checked.json()["ok"]:
            outcome["check ok"] += 1
        if draft:  # the rule editor's check, then a decision with the draft where it passes
            drafted = post("draft check", text, f"{server.url}/v1/kb/drafts/check",
                           json={"domain": "tabletop", "files": {"fuzz.lp": text}})
            if drafted is not None and drafted.status_code == 200 and drafted.json()["ok"] \
                    and installs["drafts"] < RULE_INSTALLS:
                installs["drafts"] += 1
                post("draft infer", text, f"{server.url}/v1/kb/drafts/infer", params={"horizon": 1},
                     json={"domain": "tabletop", "files": {"fuzz.lp": text}, "input": pick_and_place(3)})
        if install and installs["n"] < RULE_INSTALLS:
            installs["n"] += 1
            try:
                put = httpx.put(f"{server.url}/v1/kb/domains/fuzz", json={"files": {"fuzz.lp": text}},
                                headers={"Authorization": f"Bearer {TOKEN}"}, timeout=PATIENCE + 60)
            except httpx.TimeoutException:
                failures.append(f"install hung: {text!r}")
                outcome["install hang"] += 1
                return
            failures.extend(problems(put, f"install {text!r}"))
            outcome[f"install {put.status_code}"] += 1
            if put.status_code == 200:  # the new domain decides, or says why not
                post("infer", text, f"{server.url}/v1/infer", params={"domain": "fuzz", "horizon": 1},
                     json=pick_and_place(3))

    thrown()
    print(f"\nrule files: {dict(sorted(outcome.items()))}")
    assert not failures, failures[:5]
    assert httpx.get(f"{server.url}/readyz", timeout=5).status_code == 200
