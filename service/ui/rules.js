// The rule editor: open an installed rule file or write a new one, check it as you type
// (diagnostics at file:line:column, marked against the lines), decide the loaded input with the
// edited rules without installing them and see what changed, install them as a domain.
//
// An edit of an installed file is checked and decided as a draft that replaces that file
// (POST /v1/kb/drafts/check, /v1/kb/drafts/infer); a new file is checked by POST /v1/kb/check,
// which adds it to the core and the domain.

import * as api from './api.js';
import { drawTimeline, label } from './timeline.js';

const $ = (id) => document.getElementById(id);
const el = (tag, props = {}, ...children) => { const e = Object.assign(document.createElement(tag), props); e.append(...children); return e; };
const installed = (key) => key.includes('/');

export function initRules(state) {
  const editor = $('rule-editor'), gutter = $('rules-gutter'), files = $('rules-file'), domainSelect = $('rules-domain');
  const original = new Map(), edits = new Map(), added = new Set();
  let current = null, errorLines = new Set(), checking = 0, timer = null;

  const say = (text, error = false) => { $('rules-status').textContent = text; $('rules-status').classList.toggle('error', error); };

  function drawGutter() {
    const n = editor.value.split('\n').length;
    const out = [];
    for (let i = 1; i <= n; i++) out.push(errorLines.has(i) ? `<b>${i}</b>` : String(i));
    gutter.innerHTML = out.join('\n');
    gutter.scrollTop = editor.scrollTop;
  }

  function fileOptions() {
    const d = state.kb && state.kb.domains[domainSelect.value];
    const keys = [...(d ? d.files : []), ...added];
    const keep = current;
    files.replaceChildren(...keys.map((k) => new Option(`${k}${edits.has(k) ? ' (edited)' : ''}`, k)));
    if (keep && keys.includes(keep)) files.value = keep;
  }

  async function open(key, line) {
    if (current) edits.set(current, editor.value);
    if (!original.has(key) && installed(key)) {
      try { original.set(key, (await api.ruleFile(key)).body); } catch (e) { say(e.message, true); return; }
    }
    current = key;
    if (![...files.options].some((o) => o.value === key)) fileOptions();
    files.value = key;
    editor.value = edits.get(key) ?? original.get(key) ?? '';
    errorLines = new Set(); drawGutter();
    $('diagnostics').replaceChildren();
    say(`${key}${installed(key) ? '' : ' (new file)'}: ${editor.value.split('\n').length} lines`);
    if (line) goto(line, 1);
  }

  function goto(line, column) {
    const lines = editor.value.split('\n');
    let at = 0;
    for (let i = 0; i < Math.min(line - 1, lines.length); i++) at += lines[i].length + 1;
    at += Math.max(0, Math.min(column - 1, (lines[line - 1] || '').length));
    editor.focus();
    editor.setSelectionRange(at, at);
    const lh = parseFloat(getComputedStyle(editor).lineHeight) || 19;
    editor.scrollTop = Math.max(0, (line - 5) * lh);
    drawGutter();
  }

  function changed() {
    const out = {};
    if (current) edits.set(current, editor.value);
    for (const [k, text] of edits) if (!installed(k) || text !== original.get(k)) out[k] = text;
    return out;
  }

  function showDiagnostics(list) {
    const mine = (d) => d.file === current || d.file === current.split('/').pop();
    errorLines = new Set(list.filter((d) => mine(d) && d.severity === 'error').map((d) => d.line));
    drawGutter();
    $('diagnostics').replaceChildren(...list.map((d) => {
      const b = el('button', { type: 'button', textContent: `${d.file}:${d.line}:${d.column}: ${d.severity}: ${d.message}` });
      b.addEventListener('click', () => { if (mine(d)) goto(d.line, d.column); else open(d.file, d.line); });
      return el('li', { className: d.severity }, b);
    }));
  }

  async function check() {
    if (!current) return;
    const mine = ++checking;
    const domain = domainSelect.value;
    say(`checking ${current}…`);
    try {
      const files = { [current]: editor.value };
      const body = installed(current) ? (await api.checkDraft(files, domain)).body : (await api.check(files, domain)).body;
      if (mine !== checking) return;
      showDiagnostics(body.diagnostics);
      const errors = body.diagnostics.filter((d) => d.severity === 'error').length;
      say(body.ok ? `${current}: no errors${body.diagnostics.length ? ` (${body.diagnostics.length} warnings)` : ''}` : `${current}: ${errors} error${errors === 1 ? '' : 's'}`, !body.ok);
    } catch (e) { if (mine === checking) say(e.message, true); }
  }

  // diagnostics the service answered as an error (422 with loc "file:line:column")
  function fromError(e) {
    if (!Array.isArray(e.detail)) return null;
    const out = e.detail.filter((d) => /:\d+:\d+$/.test(d.loc || '')).map((d) => {
      const [, file, line, column] = d.loc.match(/^(.*):(\d+):(\d+)$/);
      return { file, line: +line, column: +column, severity: d.severity || 'error', message: d.msg };
    });
    return out.length ? out : null;
  }

  async function decide() {
    if (!state.chain) { say('Load and run an input first (Inspect).', true); return; }
    const draft = changed();
    if (!Object.keys(draft).length && current) draft[current] = editor.value;
    if (!Object.keys(draft).length) { say('Open or write a rule file first.', true); return; }
    say(`deciding ${state.chain.events.length} events with ${Object.keys(draft).join(', ')}…`);
    const t0 = performance.now();
    const opts = { horizon: $('opt-horizon').value, top_k: $('opt-topk').value, rollout: $('opt-rollout').value, explain: true };
    try {
      const after = (await api.inferDraft(draft, domainSelect.value, state.chain, opts)).body;
      showDiff(state.answer, after);
      say(`decided with the draft in ${((performance.now() - t0) / 1000).toFixed(1)} s (not installed)`);
    } catch (e) {
      const list = fromError(e);
      if (list) showDiagnostics(list);
      say(e.message, true);
    }
  }

  function showDiff(before, after) {
    const b = new Map((before.per_event || []).map((e) => [e.k, e])), rows = [];
    let n = 0;
    for (const e of after.per_event || []) {
      const o = b.get(e.k) || {};
      const diff = label(o.current) !== label(e.current) || label(o.next) !== label(e.next);
      n += diff;
      rows.push(el('tr', { className: diff ? 'changed' : '' }, el('td', { textContent: e.k }),
        el('td', { textContent: label(o.current) }), el('td', { textContent: label(e.current) }),
        el('td', { textContent: label(o.next) }), el('td', { textContent: label(e.next) })));
    }
    const was = el('div', { className: 'timeline' }), now = el('div', { className: 'timeline' });
    drawTimeline(was, before.segments, { testid: 'diff-segment-before' });
    drawTimeline(now, after.segments, { testid: 'diff-segment-after' });
    $('rules-diff').replaceChildren(
      el('h2', { textContent: `With the draft: ${n} of ${rows.length} events decided differently` }),
      el('p', { className: 'muted', textContent: 'segments, installed rules:' }), was,
      el('p', { className: 'muted', textContent: 'segments, draft rules:' }), now,
      el('p', { id: 'draft-text', textContent: (after.explanation && after.explanation.text) || '' }),
      el('div', { className: 'table-wrap' }, el('table', {}, el('thead', {}, el('tr', {}, ...['k', 'current (installed)', 'current (draft)', 'next (installed)', 'next (draft)'].map((h) => el('th', { scope: 'col', textContent: h })))),
        el('tbody', {}, ...rows))));
  }

  async function installDomain(e) {
    e.preventDefault();
    const name = $('install-name').value, token = $('install-token').value, domain = domainSelect.value;
    const draft = changed();
    const core = Object.keys(draft).filter((k) => k.startsWith('rules/'));
    if (core.length) { $('install-status').textContent = `${core.join(', ')}: core files cannot be installed as a domain; write the change as a new file`; return; }
    const own = ((state.kb && state.kb.domains[domain]?.files) || []).filter((f) => f.startsWith(`domains/${domain}/`));
    const out = {};
    try {
      for (const f of own) out[f.split('/').pop()] = draft[f] ?? original.get(f) ?? (await api.ruleFile(f)).body;
      for (const k of Object.keys(draft)) if (!installed(k)) out[k] = draft[k];
      $('install-status').textContent = `installing ${Object.keys(out).length} files as ${name}…`;
      const r = (await api.install(name, out, token)).body;
      $('install-status').textContent = `installed ${r.domain} (${r.files.join(', ')}), KB ${r.version}`;
    } catch (err) {
      const list = fromError(err);
      if (list) showDiagnostics(list);
      $('install-status').textContent = err.message;
    }
  }

  editor.addEventListener('input', () => { drawGutter(); clearTimeout(timer); timer = setTimeout(check, 700); });
  editor.addEventListener('scroll', () => { gutter.scrollTop = editor.scrollTop; });
  files.addEventListener('change', () => open(files.value));
  domainSelect.addEventListener('change', () => { fileOptions(); $('install-name').value = domainSelect.value; });
  $('check-rules').addEventListener('click', check);
  $('decide-with-rules').addEventListener('click', decide);
  $('install-form').addEventListener('submit', installDomain);
  $('rules-new').addEventListener('click', () => {
    const name = $('rules-new-name').value.trim();
    if (!/^[a-z0-9_][a-z0-9_.-]{0,63}\.lp$/.test(name)) { say('a new file is named like mine.lp (lower case, digits, _ . -)', true); return; }
    added.add(name); edits.set(name, edits.get(name) ?? `% ${name}: rules added to the domain\n`); fileOptions(); open(name);
  });

  state.kbListeners.push(() => {
    domainSelect.replaceChildren(...Object.keys(state.kb.domains).map((d) => new Option(d, d)));
    if (state.kb.domains.kitchen) domainSelect.value = 'kitchen';
    $('install-name').value = domainSelect.value;
    fileOptions();
  });
  // open a rule from anywhere: "kb/rules/decide.lp:46", "rules/decide.lp", "domains/kitchen/priors.lp"
  state.openRule = (where, domain) => {
    const m = String(where).match(/((?:rules|domains\/[a-z0-9_]+)\/[^/:]+\.lp)(?::(\d+))?$/);
    if (!m) return;
    if (domain && state.kb && state.kb.domains[domain]) { domainSelect.value = domain; fileOptions(); }
    state.showTab('tab-rules');
    open(m[1], m[2] ? Number(m[2]) : undefined);
  };
  state.rules = { open, check, editor };
}
