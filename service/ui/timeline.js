// The primitive timeline: one button per segment (width by its events, colour by primitive, idle
// grey), and one tick per event under it. Arrow keys move between segments.

import { primitiveColour, TEXT_ON } from './colours.js';

export const label = (d) => (d && d.primitive ? `${d.primitive}(${(d.args || []).join(', ')})` : '—');

export function drawTimeline(element, segments, { onSelect, selected = null, testid = 'segment' } = {}) {
  const buttons = segments.map((s, i) => {
    const b = document.createElement('button');
    b.type = 'button';
    b.className = `segment${s.primitive === 'idle' ? ' idle' : ''}`;
    b.dataset.testid = testid;
    b.dataset.from = s.from_k; b.dataset.to = s.to_k; b.dataset.primitive = s.primitive;
    b.style.flexGrow = String(s.to_k - s.from_k + 1);
    b.style.background = primitiveColour(s.primitive);
    b.style.color = TEXT_ON(primitiveColour(s.primitive));
    b.textContent = label(s);
    b.title = `${label(s)}: events ${s.from_k}–${s.to_k}`;
    b.setAttribute('aria-label', `${label(s)}, events ${s.from_k} to ${s.to_k}`);
    b.setAttribute('aria-pressed', String(selected !== null && selected >= s.from_k && selected <= s.to_k));
    b.tabIndex = i === 0 ? 0 : -1;
    if (onSelect) b.addEventListener('click', () => onSelect(s.to_k, s));
    b.addEventListener('keydown', (e) => {
      const step = { ArrowLeft: -1, ArrowRight: 1 }[e.key];
      if (step === undefined) return;
      const next = buttons[Math.max(0, Math.min(buttons.length - 1, i + step))];
      b.tabIndex = -1; next.tabIndex = 0; next.focus(); e.preventDefault();
    });
    return b;
  });
  element.replaceChildren(...buttons);
  return buttons;
}

export function drawTicks(element, ks, { onSelect, selected = -1, now = -1 }) {
  element.replaceChildren(...ks.map((k, col) => {
    const b = document.createElement('button');
    b.type = 'button'; b.dataset.k = k;
    b.setAttribute('aria-label', `event ${k}`);
    b.setAttribute('aria-pressed', String(col === selected));
    b.title = `event ${k}`;
    if (col === now) b.classList.add('now');
    b.tabIndex = -1;
    b.addEventListener('click', () => onSelect(col));
    return b;
  }));
}
