"""How fast the web inspector is in a real browser: Debian's Chromium, headless, driven by Playwright,
against ``esec-lam serve`` on 127.0.0.1.

    python benchmarks/ui_browser.py [--reps 5] [--objects 40] [--events 100] [--proof-nodes 250]

Three figures, each against its target:

* **load**: ``/ui`` from navigation start to the load event (the Navigation Timing entry), ``--reps``
  loads; the best says what the page costs, the median what a shared machine adds (target: best
  <= 300 ms).
* **matrix**: a synthetic pick-and-place chain of ``--objects`` objects and ``--events`` events
  (``kb.testing.scenes.pick_and_place``: 40 x 100 is 2,340 rows, 234,000 relations, 20 MB of JSON),
  handed to the page as a local file; the model's build, the first draw and 30 scrolled redraws
  (median, worst; target: first and worst <= 200 ms).
* **proof**: a proof tree of ``--proof-nodes`` nodes (3 children each, leaves inputs) opened with
  ``drawProof`` and then expanded whole with ``expandAll``, while requestAnimationFrame records the
  longest gap between frames (target: opened <= 100 ms, longest gap <= 500 ms).

Prints figures and the load average; nothing is asserted. The browser tests
(tests/service/test_ui_browser.py) check that the same views work, not how fast they are.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.serving import Server  # noqa: E402
from kb.testing.scenes import pick_and_place  # noqa: E402

CHROMIUM = os.environ.get("ESEC_LAM_CHROMIUM", "/usr/bin/chromium")

LOAD_JS = "() => { const n = performance.getEntriesByType('navigation')[0]; return n.loadEventEnd - n.startTime; }"

MATRIX_JS = """async () => {
    const chain = JSON.parse(await document.getElementById('synthetic').files[0].text());
    document.getElementById('inspect').hidden = false;
    const { MatrixModel } = await import('/ui/matrix.js');
    const m = window.esecMatrix, t0 = performance.now();
    new MatrixModel(chain);
    const model = performance.now() - t0;
    m.setChain(chain);
    const first = m.lastDrawMs, scroller = document.getElementById('matrix-scroll'), frames = [];
    for (let i = 1; i <= 30; i++) {
        scroller.scrollTop = i * 400; scroller.scrollLeft = (i % 5) * 60; frames.push(m.draw());
    }
    frames.sort((a, b) => a - b);
    return {model, first, median: frames[15], worst: frames[29], rows: m.model.rows, events: m.model.events};
}"""

PROOF_JS = """async (size) => {
    const { drawProof, expandAll } = await import('/ui/proof.js');
    let made = 0;
    const node = (depth) => {
        const n = { atom: `holds(${made++},contact,hand,cup,t,900)`, rule: 'kb/rules/state.lp:22',
                    text: 'holds(S, Ty, A, B, V, W) :- rel(S, Ty, A, B, V, W), W > 0, V != unk.', children: [] };
        if (depth < 5) for (let i = 0; i < 3 && made < size; i++) n.children.push(node(depth + 1));
        if (!n.children.length) { n.input = { k: 3, confidence: 0.9 }; delete n.rule; delete n.text; }
        return n;
    };
    const tree = node(0);
    document.getElementById('inspect').hidden = false;
    const el = document.getElementById('proof');
    let worst = 0, last = performance.now(), running = true;
    const beat = () => {
        const t = performance.now(); worst = Math.max(worst, t - last); last = t;
        if (running) requestAnimationFrame(beat);
    };
    requestAnimationFrame(beat);
    const t0 = performance.now(); drawProof(el, tree); const open = performance.now() - t0;
    const t1 = performance.now(); await expandAll(el); const all = performance.now() - t1;
    running = false;
    return { made, open, all, worst, nodes: el.querySelectorAll('[data-testid=proof-node]').length };
}"""


def verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def measure_load(page, url: str, reps: int) -> None:
    times = []
    for _ in range(reps):
        page.goto(f"{url}/ui", wait_until="load")
        times.append(page.evaluate(LOAD_JS))
    times.sort()
    print(f"load /ui, {reps} loads: best {times[0]:.0f} ms, median {statistics.median(times):.0f} ms, "
          f"worst {times[-1]:.0f} ms  (target best <= 300 ms: {verdict(times[0] <= 300)})")


def matrix_figures(page, url: str, chain: Path) -> dict:
    """The chain file drawn in /ui's event-chain matrix: the model's build, the first draw and 30
    scrolled redraws (ms), and the model's rows and events."""
    page.goto(f"{url}/ui")
    page.evaluate("() => { const i = document.createElement('input'); i.type = 'file'; i.id = 'synthetic';"
                  " document.body.append(i); }")
    page.locator("#synthetic").set_input_files(str(chain))
    return page.evaluate(MATRIX_JS)


def write_chain(folder: Path, objects: int, events: int) -> Path:
    """The synthetic pick-and-place chain as a file: it reaches the page as a local file, because
    handing 20 MB over as a script argument or a routed response costs far more than the page's work."""
    path = folder / "chain.json"
    path.write_text(json.dumps(pick_and_place(objects, events), separators=(",", ":")))
    return path


def measure_matrix(page, url: str, objects: int, events: int, folder: Path) -> None:
    path = write_chain(folder, objects, events)
    f = matrix_figures(page, url, path)
    ok = f["first"] <= 200 and f["worst"] <= 200
    print(f"matrix {objects} objects x {f['events']} events ({f['rows']} rows, {path.stat().st_size / 1e6:.0f} MB): "
          f"model {f['model']:.0f} ms, first draw {f['first']:.1f} ms, scrolled redraw median {f['median']:.1f} ms, "
          f"worst {f['worst']:.1f} ms  (target first and worst <= 200 ms: {verdict(ok)})")


def measure_proof(page, url: str, size: int) -> None:
    page.goto(f"{url}/ui")
    f = page.evaluate(PROOF_JS, size)
    ok = f["open"] <= 100 and f["worst"] <= 500
    print(f"proof of {f['nodes']} nodes: opened in {f['open']:.1f} ms, all expanded in {f['all']:.1f} ms, "
          f"longest gap between frames {f['worst']:.1f} ms  (target opened <= 100 ms, gap <= 500 ms: {verdict(ok)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--objects", type=int, default=40)
    parser.add_argument("--events", type=int, default=100)
    parser.add_argument("--proof-nodes", type=int, default=250)
    args = parser.parse_args()
    if not Path(CHROMIUM).exists():
        sys.exit(f"no browser at {CHROMIUM} (apt-get install chromium, or set ESEC_LAM_CHROMIUM)")
    from playwright.sync_api import sync_playwright

    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} CPUs")
    with Server(workers=1, cache_entries=0, ready_timeout=120) as server, sync_playwright() as p, \
            tempfile.TemporaryDirectory(prefix="esec-lam-ui-") as folder:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
        page.set_default_timeout(120_000)
        measure_load(page, server.url, args.reps)
        measure_matrix(page, server.url, args.objects, args.events, Path(folder))
        measure_proof(page, server.url, args.proof_nodes)
        browser.close()
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
