"""The web inspector at /ui in a real browser: Debian's Chromium driven headless by Playwright,
against a real uvicorn server on 127.0.0.1.

Every page is watched for console errors, uncaught exceptions and requests to anything but the
server. Screenshots of the main views go to test-output/ui/ (ESEC_LAM_TEST_OUTPUT moves it).
How fast the views are (load time, matrix draw time, proof opening) is benchmarks/ui_browser.py's
question: timed assertions fail on a loaded machine for reasons that are not the page's.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path
from urllib.parse import urlparse

import httpx
import pytest

from benchmarks.ui_browser import PROOF_JS, matrix_figures, write_chain
from service.cli import main
from tests.conftest import REPO
from tests.service.serving import serve

#: Debian's Chromium (apt-get install chromium): Playwright drives it, no browser is downloaded
CHROMIUM = os.environ.get("ESEC_LAM_CHROMIUM", "/usr/bin/chromium")

playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the dev extra)")
pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(),
                                reason=f"no browser at {CHROMIUM} (apt-get install chromium)")

TOKEN = "ui-test-token"
EXAMPLE = REPO / "kb" / "examples" / "pick_and_place.json"
OUT = Path(os.environ.get("ESEC_LAM_TEST_OUTPUT", REPO / "test-output")) / "ui"


@pytest.fixture(scope="module")
def cli_answer():
    """The CLI's answer for the bundled chain (`esec-lam infer FILE --json`, its main called here: a
    second interpreter would only add its start-up to the suite's time)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["infer", str(EXAMPLE), "--json"]) == 0
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with serve(tmp_path_factory.mktemp("ui-server"), ready_within=120, workers=1, token=TOKEN) as running:
        yield running.url


@pytest.fixture(scope="module")
def browser():
    OUT.mkdir(parents=True, exist_ok=True)
    with playwright.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield chromium
        chromium.close()


class Watched:
    """A page and what it did wrong: console errors, exceptions, requests leaving the server."""

    def __init__(self, page, origin: str):
        self.page, self.problems = page, []
        page.on("console", lambda m: m.type == "error" and self.problems.append(f"console: {m.text}"))
        page.on("pageerror", lambda e: self.problems.append(f"exception: {e}"))

        def request(r):
            where = urlparse(r.url)
            if where.scheme not in ("data", "blob") and f"{where.scheme}://{where.netloc}" != origin:
                self.problems.append(f"request outside the server: {r.url}")
        page.on("request", request)


@pytest.fixture
def page(browser, server):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    watched = Watched(context.new_page(), server)
    watched.page.set_default_timeout(120_000)
    yield watched.page
    context.close()
    assert watched.problems == []


def shot(page, name: str, full: bool = True) -> None:
    page.screenshot(path=str(OUT / f"{name}.png"), full_page=full)


def run_example(page, server) -> None:
    page.goto(f"{server}/ui")
    page.get_by_test_id("upload").set_input_files(str(EXAMPLE))
    page.get_by_role("button", name="Run").click()
    page.get_by_test_id("segment").first.wait_for()
    page.get_by_test_id("proof-node").first.wait_for()


def test_ui_loads_on_the_inspect_tab(page, server):
    page.goto(f"{server}/ui", wait_until="load")
    assert page.get_by_role("tab", name="Inspect").get_attribute("aria-selected") == "true"


def test_upload_gives_the_clis_segments_and_the_last_events_proof(page, server, cli_answer):
    run_example(page, server)
    expected = cli_answer
    segments = page.get_by_test_id("segment").all()
    got = [(s.get_attribute("data-primitive"), int(s.get_attribute("data-from")), int(s.get_attribute("data-to")),
            s.inner_text()) for s in segments]
    assert got == [(s["primitive"], s["from_k"], s["to_k"], f"{s['primitive']}({', '.join(s['args'])})")
                   for s in expected["segments"]]
    decision = page.get_by_test_id("decision")
    assert expected["current"]["primitive"] in decision.inner_text()
    # the proof of the last event, the CLI's own tree: its root atom first, every node once expanded
    proof = expected["explanation"]["proof"]
    nodes = page.get_by_test_id("proof-node")
    assert proof["atom"] in nodes.first.text_content() and proof["rule"] in nodes.first.text_content()
    page.get_by_role("button", name="Expand all").click()

    def count(n):
        return 1 + sum(count(c) for c in n.get("children", []))
    page.wait_for_function(f"() => document.querySelectorAll('[data-testid=proof-node]').length === {count(proof)}")
    assert expected["explanation"]["text"] == page.locator("#explanation-text").inner_text()
    shot(page, "inspect-chain")

    # another event: click the first segment, its decision is asked for and shown
    segments[0].click()
    page.wait_for_function("() => document.querySelector('[data-testid=decision]').innerText.includes('at event 0')")
    assert expected["segments"][0]["primitive"] in page.get_by_test_id("decision").inner_text()
    nodes.first.wait_for()
    assert nodes.first.text_content().startswith(f"current({expected['segments'][0]['primitive']}")
    # keyboard: the matrix takes arrow keys
    page.get_by_test_id("matrix").focus()
    page.keyboard.press("ArrowRight")
    page.wait_for_function("() => document.querySelector('[data-testid=decision]').innerText.includes('at event 1')")
    shot(page, "inspect-event-1")


def test_detections_upload_draws_boxes_over_the_frames(page, server, tmp_path):
    from perception.formats.detections_json import write_detections_json
    from perception.scenes import Scene
    document = write_detections_json(Scene().recording())
    for frame in document["frames"]:  # a hand's keypoints: the four corners of its box
        for d in frame["detections"]:
            if d["category"] == "hand":
                x1, y1, x2, y2 = d["box"]
                d["keypoints"] = [[x1, y1, 0.9], [x2, y1, 0.9], [x2, y2, 0.9], [x1, y2, 0.9]]
    path = tmp_path / "detections.json"
    path.write_text(json.dumps(document))
    page.goto(f"{server}/ui")
    page.get_by_test_id("upload").set_input_files(str(path))
    page.get_by_role("button", name="Run").click()
    page.get_by_test_id("segment").first.wait_for()
    # the overlay is the uploaded frames: boxes drawn means coloured pixels beyond the background
    painted = page.evaluate("""() => { const c = document.getElementById('overlay');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] > 120 || d[i + 1] > 120 || d[i + 2] > 120) n++; return n; }""")
    assert painted > 500
    assert "Detections as perceived" in page.locator("#player-note").inner_text()
    overlay = page.locator("#overlay")
    assert int(overlay.get_attribute("data-boxes")) > 0 and "boxes" in overlay.get_attribute("aria-label")
    assert int(overlay.get_attribute("data-keypoints")) == 4 * sum(
        d["category"] == "hand" for f in document["frames"] if f["frame"] == int(overlay.get_attribute("data-frame"))
        for d in f["detections"])
    # the timeline's cursor follows the frames: the last segment clicked, the cursor at its first event
    last = page.get_by_test_id("segment").last
    last.click()
    first_k = int(last.get_attribute("data-from"))
    cursor_at(page, first_k)
    shot(page, "inspect-detections")


def cursor_at(page, position: float) -> None:
    """Wait for the timeline's cursor at ``position`` (event units: k and the share of the way to k+1)."""
    page.wait_for_function(f"() => Math.abs(document.getElementById('timeline-cursor').dataset.position - {position})"
                           " < 0.05")


def painted(page, threshold: int = 0) -> int:
    """The overlay's pixels drawn on (over a video the canvas is cleared: opaque means drawn)."""
    return page.evaluate(f"""() => {{ const c = document.getElementById('overlay');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 3; i < d.length; i += 4) if (d[i] > {threshold}) n++; return n; }}""")


def test_the_bundled_clip_plays_under_what_perception_saw(page, server):
    page.goto(f"{server}/ui")
    page.get_by_label("Video fps").fill("10")   # a third of the clip's frames: the same path, in a third of the time
    page.get_by_role("button", name="Bundled clip").click()
    page.get_by_test_id("segment").first.wait_for()
    # the progress streamed while the clip was perceived reached every frame
    bar = page.get_by_test_id("progress")
    assert bar.get_attribute("data-phase") == "deciding" and float(bar.get_attribute("value")) == 100
    assert int(bar.get_attribute("data-updates")) >= 2
    assert page.locator("#progress-label").inner_text() == "Perceived all 235 frames and decided"
    assert "frames perceived" in page.locator("#status").inner_text()
    # the video plays from the file the page holds (no second download), the overlay drawn over it
    page.wait_for_function("() => document.getElementById('video').readyState >= 2")
    assert page.evaluate("() => document.getElementById('video').src").startswith("blob:")
    page.wait_for_function("() => Number(document.getElementById('overlay').dataset.boxes) > 0")
    overlay = page.locator("#overlay")
    assert painted(page) > 2000
    assert "Video with what perception saw" in page.locator("#player-note").inner_text()
    # a segment clicked seeks the video to its first event; the cursor is there
    segment = page.get_by_test_id("segment").nth(1)
    start = int(segment.get_attribute("data-from"))
    segment.click()
    cursor_at(page, start)
    at = page.evaluate("() => document.getElementById('video').currentTime")
    assert at > 0
    shot(page, "inspect-video")
    # played (from the keyboard), the cursor moves on and the overlay follows the frames
    frame = int(overlay.get_attribute("data-frame"))
    page.locator("#play").focus()
    page.keyboard.press("Space")
    page.wait_for_function(f"() => document.getElementById('video').currentTime > {at} + 0.5")
    page.keyboard.press("Space")
    assert float(page.get_by_test_id("timeline-cursor").get_attribute("data-position")) > start
    assert int(overlay.get_attribute("data-frame")) > frame
    shot(page, "inspect-video-played")
    # a phone: nothing wider than the screen
    page.set_viewport_size({"width": 390, "height": 844})
    assert page.evaluate("() => document.documentElement.scrollWidth") <= 390
    shot(page, "phone-video", full=False)


def test_a_video_the_browser_cannot_play_gets_its_boxes_on_a_blank_canvas(page, server):
    # the bundled mp4 itself: MPEG-4 part 2, which no browser plays (perceived at 5 fps, by motion)
    page.goto(f"{server}/ui")
    page.get_by_label("Video fps").fill("5")
    page.get_by_test_id("upload").set_input_files(str(REPO / "perception" / "examples" / "pick_and_place.mp4"))
    page.get_by_role("button", name="Run").click()
    page.get_by_test_id("segment").first.wait_for()
    page.wait_for_function("() => document.getElementById('player-note').innerText.includes('cannot play')")
    assert page.locator("#video").is_hidden()
    assert "Detections as perceived" in page.locator("#player-note").inner_text()
    assert int(page.locator("#overlay").get_attribute("data-boxes")) > 0
    shot(page, "inspect-unplayable-video")


def test_a_broken_rule_gets_file_line_column_diagnostics(page, server):
    page.goto(f"{server}/ui")
    page.get_by_role("tab", name="Rules").click()
    page.get_by_label("New file").fill("broken.lp")
    page.get_by_role("button", name="Add").click()
    editor = page.get_by_test_id("rule-editor")
    editor.fill("ok(1).\nfoo(X) :- bar(X.\n")
    page.get_by_test_id("check-rules").click()
    first = page.get_by_test_id("diagnostics").locator("li").first
    first.wait_for()
    assert first.inner_text().startswith("broken.lp:2:")
    assert page.locator("#rules-gutter b").inner_text() == "2"
    # an installed file edited: checked as a draft that replaces it
    page.locator("#rules-file").select_option("rules/primitives.lp")
    page.wait_for_function("() => document.getElementById('rule-editor').value.includes('template(')")
    editor.press("Control+End")
    editor.type("\ntemplate(grasp \"x\").")
    page.get_by_test_id("check-rules").click()
    page.wait_for_function("() => [...document.querySelectorAll('[data-testid=diagnostics] li')]"
                           ".some(li => li.innerText.startsWith('rules/primitives.lp:'))")
    shot(page, "rules-diagnostics")


def test_decide_with_edited_rules_without_installing(page, server):
    run_example(page, server)
    page.get_by_role("tab", name="Rules").click()
    page.locator("#rules-file").select_option("rules/primitives.lp")
    page.wait_for_function("() => document.getElementById('rule-editor').value.includes('template(')")
    text = page.get_by_test_id("rule-editor").input_value()
    assert "withdraws from {a2}" in text
    page.get_by_test_id("rule-editor").fill(text.replace("withdraws from {a2}", "backs away from {a2}"))
    page.get_by_test_id("decide-with-rules").click()
    page.locator("#draft-text").wait_for()
    assert "backs away from cup" in page.locator("#draft-text").inner_text()
    assert "0 of 7 events decided differently" in page.locator("#rules-diff").inner_text()
    shot(page, "rules-decided-with-draft")
    # installed rules unchanged: the page's own answer still says "withdraws"
    page.get_by_role("tab", name="Inspect").click()
    assert "withdraws from cup" in page.locator("#explanation-text").inner_text()


def test_installing_needs_the_token(expected_errors, server):
    page = expected_errors
    page.goto(f"{server}/ui")
    page.get_by_role("tab", name="Rules").click()
    page.get_by_label("Install as domain").fill("mine")
    page.get_by_label("Token").fill("not-the-token")
    page.get_by_role("button", name="Install").click()
    page.wait_for_function("() => document.getElementById('install-status').innerText.startsWith('401')")
    assert not (REPO / "kb" / "domains" / "mine").exists()


@pytest.fixture
def expected_errors(browser, server):
    """A watched page for a test that provokes a refusal on purpose: the browser logs the 401 as a
    console error, which is then expected."""
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    watched = Watched(context.new_page(), server)
    watched.page.set_default_timeout(120_000)
    yield watched.page
    context.close()
    assert [p for p in watched.problems if "status of 401" not in p] == []


def test_a_live_session_shows_decisions_as_events_arrive(page, server):
    chain = json.loads(EXAMPLE.read_text())
    sid = httpx.post(f"{server}/v1/sessions", json={"domain": "kitchen"}, timeout=30).json()["id"]
    page.goto(f"{server}/ui#session={sid}")
    rows = page.locator("#live-events tbody tr")
    for i, event in enumerate(chain["events"][:3]):
        body = {"objects": chain["objects"], "events": [event]} if i == 0 else {"events": [event]}
        answer = httpx.post(f"{server}/v1/sessions/{sid}/events", json=body, timeout=60).json()
        page.wait_for_function(f"() => document.querySelectorAll('#live-events tbody tr').length === {i + 1}")
        assert rows.first.locator("td").nth(1).inner_text().startswith(answer["current"]["primitive"])
    assert [s.inner_text() for s in page.get_by_test_id("live-segment").all()] == [
        f"{s['primitive']}({', '.join(s['args'])})" for s in answer["segments"]]
    shot(page, "live-session")


def test_a_40_object_100_event_matrix_draws_every_row_and_scrolls(page, server, tmp_path):
    drawn = matrix_figures(page, server, write_chain(tmp_path, 40, 100))
    assert drawn["rows"] == 40 * 39 // 2 * 3 and drawn["events"] == 100
    # draw() reports the milliseconds it took: a number for the first draw and for each of 30 scrolled
    # redraws means the rows in view were drawn (how fast is benchmarks/ui_browser.py's question)
    assert drawn["first"] >= 0 and drawn["worst"] >= drawn["median"] >= 0
    page.evaluate("() => { document.getElementById('matrix-scroll').scrollTop = 0; window.esecMatrix.draw(); }")
    page.get_by_test_id("matrix").screenshot(path=str(OUT / "matrix-40x100.png"))


def test_a_250_node_proof_opens_and_expands_whole(page, server):
    page.goto(f"{server}/ui")
    figures = page.evaluate(PROOF_JS, 250)
    assert figures["made"] == 250 and figures["nodes"] == 250


def test_usable_on_a_phone(browser, server):
    context = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=2, is_mobile=True)
    page = context.new_page()
    run_example(page, server)
    assert page.evaluate("() => document.documentElement.scrollWidth") <= 390
    shot(page, "phone-inspect")
    page.get_by_role("tab", name="Knowledge base").click()
    page.locator("#kb-primitives table").wait_for()
    shot(page, "phone-kb", full=False)
    context.close()


def test_the_knowledge_base_browser(page, server):
    page.goto(f"{server}/ui")
    page.get_by_role("tab", name="Knowledge base").click()
    page.locator("#kb-domain option[value=kitchen]").wait_for(state="attached")
    page.locator("#kb-domain").select_option("kitchen")
    table = page.locator("#kb-primitives table", has_text="grasp")
    table.wait_for()
    described = httpx.get(f"{server}/v1/kb", timeout=60).json()["domains"]["kitchen"]
    assert table.locator("tbody tr").count() == len(described["primitives"])
    assert "the {r1} {a1} grasps {a2}" in table.inner_text()
    assert page.locator("#kb-files li").count() == len(described["files"])
    shot(page, "kb-browser")
    # a rule file opens in the editor
    page.locator("#kb-files button", has_text="rules/decide.lp").click()
    page.wait_for_function("() => document.getElementById('rule-editor').value.includes('current(')")


def test_ci_installs_the_browser_like_the_readme():
    ci = (REPO / ".ci" / "run").read_text().splitlines()[-1]
    readme = (REPO / "README.md").read_text()
    assert ci in readme and "apt-get install -y -qq chromium" in ci
