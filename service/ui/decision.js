// The decision of one event: current, alternatives, next and the rollout with their scores; the
// explanation's text; for idle the closest instance and the conditions it lacked.

import { primitiveColour, TEXT_ON } from './colours.js';
import { label } from './timeline.js';

const el = (tag, props = {}, ...children) => { const e = Object.assign(document.createElement(tag), props); e.append(...children); return e; };
const num = (x) => (typeof x === 'number' ? x.toFixed(3) : '—');
const chip = (d) => {
  const c = primitiveColour(d && d.primitive);
  return el('span', { className: `chip${d && d.primitive === 'idle' ? ' idle' : ''}`, textContent: label(d), style: `background:${c};color:${TEXT_ON(c)}` });
};
const cond = (e) => `${e.type}(${e.subject}, ${e.object}) = ${e.value}`;

function scores(d) {
  const parts = [`score ${num(d.score)}`];
  if (d.sigma !== undefined) parts.push(`σ ${num(d.sigma)}`);
  if (d.prior !== undefined) parts.push(`ψ ${num(d.prior)}`);
  return el('span', { className: 'score muted', textContent: parts.join(' · ') });
}

function evidence(d) {
  if (!d || !d.evidence || !d.evidence.length) return '';
  return el('details', {}, el('summary', { textContent: `evidence (${d.evidence.length})` }),
    el('ul', {}, ...d.evidence.map((e) => el('li', { className: 'cond', textContent: `${e.phase}: ${cond(e)} (${num(e.confidence)})` }))));
}

export function drawDecision(element, answer, k) {
  const rows = [];
  const line = (name, d, extra = '') => rows.push(el('span', { className: 'label', textContent: name }), el('span', {}, chip(d), ' ', extra), scores(d || {}));
  line('current', answer.current, `at event ${k}`);
  rows.push(el('span'), el('span', {}, evidence(answer.current)), el('span'));
  line('next', answer.next);
  rows.push(el('span'), el('span', {}, evidence(answer.next)), el('span'));
  const parts = [el('div', { className: 'decision-grid' }, ...rows)];
  const alts = answer.alternatives || [];
  parts.push(el('h3', { textContent: `Alternatives (${alts.length})` }),
    alts.length ? el('ul', { className: 'alts' }, ...alts.map((a) => el('li', {}, chip(a), ' ', scores(a))))
                : el('p', { className: 'muted', textContent: 'none feasible' }));
  const roll = answer.rollout || [];
  parts.push(el('h3', { textContent: `Rollout (${roll.length} steps, ${answer.rollout_mode || 'greedy'})` }),
    el('ol', { className: 'rollout' }, ...roll.map((s) => el('li', {}, chip(s), ' ', scores(s),
      s.effects && s.effects.length ? el('div', { className: 'cond muted', textContent: '→ ' + s.effects.map(cond).join('; ') }) : ''))));
  const margin = answer.explanation && answer.explanation.margin;
  if (margin) parts.push(el('p', { className: 'muted', textContent: `margin to the runner-up: current ${num(margin.current)}, next ${num(margin.next)}` }));
  if (answer.roles && Object.keys(answer.roles).length) {
    parts.push(el('p', { className: 'muted', textContent: 'roles: ' + Object.entries(answer.roles).map(([o, r]) => `${o}: ${[].concat(r).join('/')}`).join(', ') }));
  }
  element.replaceChildren(...parts);
}

export function drawIdle(element, idle) {
  if (!idle) { element.replaceChildren(); return; }
  const rows = (idle.conditions || []).map((c) => el('tr', { className: c.met ? 'met' : 'unmet' },
    el('td', { textContent: c.met ? '✓ met' : '✗ failed' }), el('td', { textContent: `${c.phase} @${c.k}` }),
    el('td', { className: 'cond', textContent: cond(c) }), el('td', { className: 'cond', textContent: `observed ${c.observed ?? 'UNK'}` }),
    el('td', { textContent: num(c.confidence) })));
  element.replaceChildren(
    el('h3', { textContent: 'Idle: the closest instance' }),
    el('p', {}, chip(idle), ` σ ${num(idle.sigma)}, ${num(idle.short)} short of τ_feas`),
    el('table', {}, el('thead', {}, el('tr', {}, ...['', 'phase', 'condition', 'observed', 'confidence'].map((h) => el('th', { scope: 'col', textContent: h })))),
      el('tbody', {}, ...rows)));
}
