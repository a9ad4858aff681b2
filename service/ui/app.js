// The inspector's page: tabs, the input, and the inspect view (player, timeline, matrix,
// decision, explanation, proof). The other views live in kb.js, rules.js and live.js.

import * as api from './api.js';
import { drawDecision, drawIdle } from './decision.js';
import { initKb } from './kb.js';
import { initLive } from './live.js';
import { legend, Matrix } from './matrix.js';
import { Player } from './player.js';
import { collapseAll, drawProof, expandAll } from './proof.js';
import { initRules } from './rules.js';
import { drawTicks, drawTimeline, label } from './timeline.js';

const $ = (id) => document.getElementById(id);
const VIDEO = /\.(mp4|avi|webm|mkv)$/i;

// what the views share: the loaded input, its answer and the event chain
export const state = { input: null, answer: null, chain: null, decisions: new Map(), selected: -1, kb: null, listeners: [] };

function status(text, error = false) { const s = $('status'); s.textContent = text; s.classList.toggle('error', error); }

// ---- tabs -------------------------------------------------------------------------------------
function initTabs() {
  const tabs = [...document.querySelectorAll('[role=tab]')];
  const show = (tab) => {
    for (const t of tabs) {
      const on = t === tab;
      t.setAttribute('aria-selected', String(on)); t.tabIndex = on ? 0 : -1;
      $(t.getAttribute('aria-controls')).hidden = !on;
    }
    if (tab.id === 'tab-inspect' && matrix.model) matrix.schedule();
  };
  tabs.forEach((t, i) => {
    t.addEventListener('click', () => show(t));
    t.addEventListener('keydown', (e) => {
      const step = { ArrowLeft: -1, ArrowRight: 1 }[e.key];
      if (step === undefined) return;
      const next = tabs[(i + step + tabs.length) % tabs.length]; show(next); next.focus(); e.preventDefault();
    });
  });
  state.showTab = (id) => show($(id));
}

// ---- the inspect view ---------------------------------------------------------------------------
const matrix = new Matrix($('matrix-scroll'), $('matrix-spacer'), $('matrix'), {
  onSelect: (col) => selectEvent(col),
  onHover: (c) => { $('matrix-tip').textContent = c ? `event ${c.k}: ${c.type}(${c.subject}, ${c.object}) = ${c.value}, confidence ${c.confidence.toFixed(2)}${c.changed ? ', changed' : ''}` : ''; },
});
window.esecMatrix = matrix;   // for measuring in the browser (draw time of the visible window)
legend($('matrix-legend'));

const player = new Player({ video: $('video'), canvas: $('overlay'), scrub: $('scrub'), play: $('play'), position: $('position'), note: $('player-note') },
  { onEvent: (col) => { matrix.setNow(col); ticks(); }, onPosition: (x, n) => cursor(x, n) });

// the timeline's cursor: where the player is, in event units (segments are as wide as their events)
function cursor(x, n) {
  const c = $('timeline-cursor');
  c.hidden = false; c.style.left = `${(100 * x) / n}%`;
  c.dataset.position = x.toFixed(3);
}

function options() {
  return { horizon: $('opt-horizon').value, top_k: $('opt-topk').value, rollout: $('opt-rollout').value,
           domain: $('opt-domain').value || undefined, explain: true };
}

async function choose(file) {
  if (!file) return;
  if (VIDEO.test(file.name) || /\.zip$/i.test(file.name) || file.type.startsWith('video/')) {
    state.input = { kind: /\.zip$/i.test(file.name) ? 'zip' : 'video', file, name: file.name };
  } else {
    let document;
    try { document = JSON.parse(await file.text()); } catch (e) { status(`${file.name} is not JSON: ${e.message}`, true); return; }
    state.input = { kind: document && document.format === 'esec/1' ? 'chain' : 'detections', document, name: file.name };
  }
  $('run').disabled = false;
  status(`${file.name}: ${state.input.kind === 'chain' ? 'an esec/1 chain' : state.input.kind}. Run it.`);
}

async function run() {
  const input = state.input;
  if (!input) return;
  $('run').disabled = true;
  const started = performance.now();
  const row = $('progress-row'), bar = $('progress'), label = $('progress-label'), time = $('progress-time');
  let timer = null;
  const perceived = input.kind === 'video' || input.kind === 'zip';
  row.hidden = !perceived;
  try {
    let result;
    if (input.kind === 'chain' || input.kind === 'detections') {
      status(`Deciding ${input.name}…`);
      result = await api.infer(input.document, { ...options(), detections: input.kind === 'detections' || undefined });
    } else {
      status(`Sending ${input.name} (${(input.file.size / 1e6).toFixed(1)} MB)…`);
      bar.value = 0; bar.dataset.updates = '0'; bar.dataset.phase = 'upload';
      timer = setInterval(() => { time.textContent = `${((performance.now() - started) / 1000).toFixed(0)} s`; }, 250);
      result = await api.upload(input.file, { ...options(), fps: $('opt-fps').value || undefined, detections: true },
        (phase, at) => showProgress(phase, at), input.profile ? { profile: input.profile } : {});
    }
    show(result.body, result.version);
    const frames = result.body.detections ? `, ${result.body.detections.frames.length} frames perceived` : '';
    if (perceived) label.textContent = `Perceived${bar.dataset.phase === 'deciding' ? ` all ${bar.dataset.frames} frames` : ''} and decided`;
    status(`${input.name}: ${state.chain.events.length} events, ${result.body.segments.length} segments${frames}, in ${((performance.now() - started) / 1000).toFixed(1)} s.`);
  } catch (e) {
    status(`${input.name}: ${e.message}`, true);
    if (perceived) label.textContent = `Stopped: ${label.textContent}`;
  } finally {
    clearInterval(timer); $('run').disabled = false;
    if (perceived) time.textContent = `${((performance.now() - started) / 1000).toFixed(1)} s`;
  }
}

// upload: the share of the file sent; perceiving: the frames done of all (the stream's progress lines)
function showProgress(phase, at) {
  const bar = $('progress'), label = $('progress-label');
  bar.dataset.phase = phase;
  if (phase === 'upload') {
    label.textContent = 'Uploading';
    if (at === null) bar.removeAttribute('value'); else bar.value = 100 * at;
    return;
  }
  bar.dataset.updates = String(Number(bar.dataset.updates || 0) + 1);
  if (phase === 'sent') { label.textContent = 'Sent; waiting for a worker'; bar.removeAttribute('value'); return; }
  const { phase: step, frames_done: done, frames_total: total } = at;
  bar.dataset.phase = step; bar.dataset.frames = String(done);
  if (total) bar.value = Math.min(100, (100 * done) / total); else bar.removeAttribute('value');
  label.textContent = step === 'deciding' ? `Perceived all ${done} frames; deciding`
    : `Perceiving: frame ${done}${total ? ` of ${total}` : ''}`;
  bar.setAttribute('aria-valuetext', label.textContent);
}

let videoUrl = null;

function show(answer, version) {
  state.answer = answer;
  state.chain = answer.chain || state.input.document;
  state.decisions = new Map([[state.chain.events.length - 1, answer]]);
  if (version) $('kb-version').textContent = `KB ${version}`;
  $('inspect').hidden = false;
  $('matrix-size').textContent = `(${new Set(state.chain.events.flatMap((e) => e.relations.map((r) => `${r.subject}|${r.object}`))).size} pairs × ${state.chain.events.length} events)`;
  matrix.setChain(state.chain);
  if (videoUrl) URL.revokeObjectURL(videoUrl);
  videoUrl = null;
  // the video plays from the file the browser holds (an object URL): nothing is fetched twice
  let source = { kind: 'chain' };
  if (state.input.kind === 'video') source = { kind: 'video', url: (videoUrl = URL.createObjectURL(state.input.file)), detections: answer.detections };
  else if (answer.detections) source = { kind: 'detections', document: answer.detections };
  else if (state.input.kind === 'detections') source = { kind: 'detections', document: state.input.document };
  player.load(source, state.chain, (col) => label(currentAt(col)));
  selectEvent(state.chain.events.length - 1);
  for (const f of state.listeners) f();
}

function currentAt(col) {
  const k = state.chain.events[col]?.k;
  return (state.answer.per_event || []).find((e) => e.k === k)?.current;
}

function ticks() {
  drawTicks($('event-ticks'), state.chain.events.map((e) => e.k), { onSelect: selectEvent, selected: state.selected, now: player.col });
}

let asked = 0;
// decide event col; the player goes to event `at` (a segment: its first event, decided at its last)
async function selectEvent(col, at = col) {
  if (!state.chain || col < 0 || col >= state.chain.events.length) return;
  state.selected = col;
  const k = state.chain.events[col].k, index = (k) => state.chain.events.findIndex((e) => e.k === k);
  drawTimeline($('timeline'), state.answer.segments, { onSelect: (to, s) => selectEvent(index(to), index(s.from_k)), selected: k });
  ticks();
  matrix.select(col);
  player.showEvent(at);
  let answer = state.decisions.get(col);
  const mine = ++asked;
  if (!answer) {
    $('decision-body').textContent = `Deciding event ${k}…`;
    // the decision at k depends on the states at k and k-1 only: the chain up to k decides it
    try {
      answer = (await api.infer({ ...state.chain, events: state.chain.events.slice(0, col + 1) }, options())).body;
    } catch (e) { if (mine === asked) $('decision-body').textContent = e.message; return; }
    state.decisions.set(col, answer);
    if (mine !== asked) return;
  }
  drawDecision($('decision-body'), answer, k);
  const ex = answer.explanation || {};
  $('explanation-text').textContent = ex.text || '';
  drawIdle($('idle'), ex.idle);
  matrix.setTrace(ex.trace);
  const first = (ex.trace || [])[0];
  if (first) { const row = matrix.model.row(first.subject, first.object, first.type); if (row >= 0) matrix.scrollToRow(row); }
  proof();
}

function proof() {
  const answer = state.decisions.get(state.selected);
  const ex = (answer && answer.explanation) || {};
  const tree = ex[$('proof-which').value];
  const t0 = performance.now();
  const n = drawProof($('proof'), tree, { onRule: (where) => state.openRule(where) });
  $('proof-size').textContent = tree ? `${n} nodes, drawn in ${(performance.now() - t0).toFixed(0)} ms` : '';
}

async function example(kind) {
  try {
    if (kind === 'chain') {
      const document = (await api.request('GET', 'examples/chain.json')).body;
      state.input = { kind: 'chain', document, name: 'the bundled chain (kb/examples/pick_and_place.json)' };
    } else {
      // the bundled clip's frames as VP8 (browsers play no MPEG-4 part 2, the mp4's codec): the
      // page uploads and plays this one file
      const blob = await (await fetch('examples/clip.webm')).blob();
      const profile = await (await fetch('examples/clip.profile.json')).text();   // its objects' colours
      state.input = { kind: 'video', file: new File([blob], 'pick_and_place.webm', { type: 'video/webm' }), profile,
                      name: 'the bundled clip (perception/examples/pick_and_place.mp4 as VP8 WebM, with its colour profile)' };
    }
    $('run').disabled = false;
    await run();
  } catch (e) { status(e.message, true); }
}

async function loadKb() {
  try {
    state.kb = (await api.kb()).body;
    $('kb-version').textContent = `KB ${state.kb.version}`;
    for (const d of Object.keys(state.kb.domains)) $('opt-domain').append(new Option(d, d));
    for (const f of state.kbListeners || []) f();
  } catch (e) { status(`GET /v1/kb: ${e.message}`, true); }
}

initTabs();
$('upload').addEventListener('change', (e) => choose(e.target.files[0]));
$('input-form').addEventListener('submit', (e) => { e.preventDefault(); run(); });
$('example-chain').addEventListener('click', () => example('chain'));
$('example-clip').addEventListener('click', () => example('clip'));
$('proof-which').addEventListener('change', proof);
$('proof-expand').addEventListener('click', () => expandAll($('proof')));
$('proof-collapse').addEventListener('click', () => collapseAll($('proof')));
for (const kind of ['dragover', 'drop']) {
  document.addEventListener(kind, (e) => {
    e.preventDefault();
    if (kind === 'drop' && e.dataTransfer.files[0]) { state.showTab('tab-inspect'); choose(e.dataTransfer.files[0]).then(run); }
  });
}
state.kbListeners = [];
initKb(state);
initRules(state);
initLive(state);
loadKb();
