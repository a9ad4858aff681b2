// The knowledge base browser: per domain its primitives (slots, pre- and post-conditions,
// verbal template, affordance cues), rule files, constants and transition priors.

import * as api from './api.js';

const $ = (id) => document.getElementById(id);
const el = (tag, props = {}, ...children) => { const e = Object.assign(document.createElement(tag), props); e.append(...children); return e; };
const condition = (slots) => ([type, i, j, value]) => `${type}(${slots[i - 1] ?? i}, ${slots[j - 1] ?? j}) = ${value}`;

export function initKb(state) {
  const select = $('kb-domain');
  const libraries = new Map();
  async function show() {
    const name = select.value, domain = state.kb && state.kb.domains[name];
    if (!domain) return;
    $('kb-files').replaceChildren(...domain.files.map((f) => {
      const b = el('button', { type: 'button', textContent: f, title: 'open in the rule editor' });
      b.addEventListener('click', () => state.openRule(f, name));
      return el('li', {}, b);
    }));
    let lib = libraries.get(name);
    if (!lib) {
      $('kb-summary').textContent = 'loading the library…';
      try { lib = (await api.library(name)).body; libraries.set(name, lib); } catch (e) { $('kb-summary').textContent = e.message; return; }
    }
    if (select.value !== name) return;
    const prims = Object.entries(domain.primitives);
    $('kb-summary').textContent = `${prims.length} primitives, ${domain.files.length} rule files, ${Object.keys(lib.affordances).length} categories with affordances`;
    $('kb-primitives').replaceChildren(el('table', {},
      el('thead', {}, el('tr', {}, ...['primitive', 'slots', 'pre-conditions', 'post-conditions', 'template', 'cues'].map((h) => el('th', { scope: 'col', textContent: h })))),
      el('tbody', {}, ...prims.map(([p, d]) => el('tr', {},
        el('th', { scope: 'row', textContent: p }), el('td', { textContent: d.slots.join(', ') }),
        el('td', { className: 'cond' }, ...d.pre.map(condition(d.slots)).flatMap((c) => [c, el('br')])),
        el('td', { className: 'cond' }, ...d.post.map(condition(d.slots)).flatMap((c) => [c, el('br')])),
        el('td', { textContent: lib.templates[p] ?? `(default) ${lib.templates.default ?? ''}` }),
        el('td', { className: 'cond', textContent: (lib.cues[p] || []).map((c) => `${d.slots[c.slot - 1] ?? c.slot}: ${c.affordance}`).join(', ') }))))));
    $('kb-constants').replaceChildren(el('p', { className: 'cond', textContent: Object.entries(lib.constants).map(([k, v]) => `${k} = ${v}`).join(' · ') }));
    const names = [...new Set(lib.priors.flatMap((p) => [p.after, p.primitive]))].sort();
    const table = new Map(lib.priors.map((p) => [`${p.after}|${p.primitive}`, p.permille]));
    const max = Math.max(1, ...lib.priors.map((p) => p.permille));
    $('kb-priors').replaceChildren(el('table', { className: 'priors' },
      el('thead', {}, el('tr', {}, el('th', { scope: 'col', textContent: 'after \\ next' }), ...names.map((n) => el('th', { scope: 'col', textContent: n })))),
      el('tbody', {}, ...names.map((a) => el('tr', {}, el('th', { scope: 'row', textContent: a }), ...names.map((b) => {
        const w = table.get(`${a}|${b}`);
        return el('td', { textContent: w ?? '', style: w ? `background: rgba(31,95,191,${(0.8 * w) / max})` : '' });
      }))))));
  }
  select.addEventListener('change', show);
  state.kbListeners.push(() => {
    select.replaceChildren(...Object.keys(state.kb.domains).map((d) => new Option(d, d)));
    if (state.kb.domains.kitchen) select.value = 'kitchen';
    show();
  });
}
