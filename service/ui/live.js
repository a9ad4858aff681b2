// A live session: the decisions of a robot's session (POST /v1/sessions/{id}/events) appear as
// its events arrive, read with GET /v1/sessions/{id}. A loaded chain can also be replayed as a
// new session, one event at a time, to see the same thing without a robot.

import * as api from './api.js';
import { drawTimeline, label } from './timeline.js';

const $ = (id) => document.getElementById(id);
const el = (tag, props = {}, ...children) => { const e = Object.assign(document.createElement(tag), props); e.append(...children); return e; };
const num = (x) => (typeof x === 'number' ? x.toFixed(3) : '—');
const POLL_MS = 500;

export function initLive(state) {
  let watching = null, timer = null, seen = -1;
  const say = (text, error = false) => { $('live-status').textContent = text; $('live-status').classList.toggle('error', error); };

  function render(s) {
    drawTimeline($('live-timeline'), s.segments, { testid: 'live-segment' });
    const rows = s.per_event.map((e, i) => el('tr', { className: i === s.per_event.length - 1 ? 'changed' : '' },
      el('td', { textContent: e.k }), el('td', { textContent: label(e.current) }), el('td', { className: 'score', textContent: num(e.current?.score) }),
      el('td', { textContent: label(e.next) }), el('td', { className: 'score', textContent: num(e.next?.score) })));
    $('live-events').tBodies[0].replaceChildren(...rows.reverse());
  }

  async function poll() {
    if (!watching) return;
    const id = watching;
    try {
      const s = (await api.session(id)).body;
      if (id !== watching) return;
      if (s.per_event.length !== seen) {
        seen = s.per_event.length;
        render(s);
        const last = s.per_event[s.per_event.length - 1];
        say(`session ${id} (${s.domain}): ${seen} events decided${last ? `, latest: ${label(last.current)}` : ''}`);
      }
    } catch (e) {
      say(`session ${id}: ${e.message}`, true);
      if (e.status === 404) { stop(); return; }
    }
    if (id === watching) timer = setTimeout(poll, POLL_MS);
  }

  function watch(id) {
    stop();
    watching = id; seen = -1; $('live-id').value = id; $('live-stop').disabled = false;
    say(`watching session ${id}…`);
    poll();
  }

  function stop() { watching = null; clearTimeout(timer); $('live-stop').disabled = true; }

  async function replay() {
    if (!state.chain) { say('Load and run an input first (Inspect).', true); return; }
    const chain = state.chain;
    try {
      const s = (await api.newSession({ domain: chain.domain || 'kitchen', horizon: Number($('opt-horizon').value), top_k: Number($('opt-topk').value) })).body;
      watch(s.id);
      for (let i = 0; i < chain.events.length; i++) {
        if (watching !== s.id) return;
        await api.append(s.id, i === 0 ? { objects: chain.objects, events: [chain.events[0]] } : { events: [chain.events[i]] });
      }
    } catch (e) { say(e.message, true); }
  }

  $('live-form').addEventListener('submit', (e) => { e.preventDefault(); const id = $('live-id').value.trim(); if (id) watch(id); });
  $('live-stop').addEventListener('click', () => { stop(); say('stopped'); });
  $('live-replay').addEventListener('click', replay);
  const fromHash = new URLSearchParams(location.hash.slice(1)).get('session');
  if (fromHash) { state.showTab('tab-live'); watch(fromHash); }
}
