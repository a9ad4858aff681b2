// The eSEC matrix on a canvas: one row per object pair and relation type, one column per event;
// colour by value, opacity by confidence (blended over white), a dark corner mark where the value
// changed from the previous event, the explanation's trace outlined, the chosen event framed.
//
// Only the visible window is drawn (cells written as pixels into one ImageData, then the labels),
// so a 40-object, 100-event chain (780 pairs, 2340 rows) costs the same per frame as a small one;
// scrolling redraws on the next animation frame.

import { VALUES, valueColour } from './colours.js';

const TYPES = ['contact', 'ssr', 'dsr'];
const CELL_W = 14, CELL_H = 10, LABEL_W = 190, HEAD_H = 18, LEVELS = 16;

function rgb(colour) {
  const c = document.createElement('canvas').getContext('2d');
  c.fillStyle = colour; c.fillRect(0, 0, 1, 1);
  const [r, g, b] = c.getImageData(0, 0, 1, 1).data;
  return [r, g, b];
}

export class MatrixModel {
  // chain: an esec/1 document. Rows are pairs in the order first met, each with its three types.
  constructor(chain) {
    const events = chain.events || [];
    const pairs = new Map();
    this.valueNames = [['', 'absent']];   // index -> [type, value]; 0 is "absent"
    this.byType = TYPES.map(() => new Map());
    for (const type of TYPES) for (const v of Object.keys(VALUES[type])) this.#value(TYPES.indexOf(type), v);
    // one pass over the relations into flat arrays (pairs are numbered as first met), then the cells
    let total = 0;
    for (const e of events) total += (e.relations || []).length;
    const rp = new Int32Array(total), rt = new Uint8Array(total), rc = new Int32Array(total);
    const rv = new Uint8Array(total), rf = new Float32Array(total);
    let n = 0;
    events.forEach((e, col) => {
      for (const r of e.relations || []) {
        const t = TYPES.indexOf(r.type);
        if (t < 0) continue;
        const key = `${r.subject}\u0000${r.object}`;
        let p = pairs.get(key);
        if (p === undefined) { p = pairs.size; pairs.set(key, p); }
        rp[n] = p; rt[n] = t; rc[n] = col; rv[n] = this.#value(t, r.value); rf[n] = r.confidence ?? 0; n++;
      }
    });
    this.pairs = [...pairs.keys()].map((k) => k.split('\u0000'));
    this.rows = this.pairs.length * TYPES.length;
    this.events = events.length;
    this.ks = events.map((e) => e.k);
    const cells = this.rows * this.events;
    this.value = new Uint8Array(cells);        // cell = row * events + column
    this.confidence = new Float32Array(cells);
    this.changed = new Uint8Array(cells);
    for (let i = 0; i < n; i++) {
      const cell = (rp[i] * TYPES.length + rt[i]) * this.events + rc[i];
      this.value[cell] = rv[i]; this.confidence[cell] = rf[i];
    }
    for (let row = 0; row < this.rows; row++) {
      for (let col = 1; col < this.events; col++) {
        const cell = row * this.events + col;
        if (this.value[cell] !== this.value[cell - 1]) this.changed[cell] = 1;
      }
    }
    this.rowOf = pairs;
  }

  #value(t, value) {
    const known = this.byType[t].get(value);
    if (known !== undefined) return known;
    this.byType[t].set(value, this.valueNames.length);
    this.valueNames.push([TYPES[t], value]);
    return this.valueNames.length - 1;
  }

  cell(row, col) {
    const i = row * this.events + col;
    const [a, b] = this.pairs[Math.floor(row / TYPES.length)];
    return { k: this.ks[col], subject: a, object: b, type: TYPES[row % TYPES.length],
             value: this.valueNames[this.value[i]][1], confidence: this.confidence[i], changed: !!this.changed[i] };
  }

  row(subject, object, type) {
    const p = this.rowOf.get(`${subject}\u0000${object}`) ?? this.rowOf.get(`${object}\u0000${subject}`);
    return p === undefined ? -1 : p * TYPES.length + TYPES.indexOf(type);
  }
}

export class Matrix {
  constructor(scroller, spacer, canvas, { onSelect = () => {}, onHover = () => {} } = {}) {
    this.scroller = scroller; this.spacer = spacer; this.canvas = canvas;
    this.onSelect = onSelect; this.onHover = onHover;
    this.model = null; this.selected = -1; this.now = -1; this.trace = [];
    this.lastDrawMs = 0; this.pending = false;
    scroller.addEventListener('scroll', () => this.schedule(), { passive: true });
    new ResizeObserver(() => this.schedule()).observe(scroller);
    canvas.addEventListener('click', (e) => { const hit = this.#hit(e); if (hit) this.onSelect(hit.col); });
    canvas.addEventListener('mousemove', (e) => { const hit = this.#hit(e); this.onHover(hit ? this.model.cell(hit.row, hit.col) : null); });
    canvas.addEventListener('keydown', (e) => this.#key(e));
  }

  // the blended RGBA (as one little-endian uint32) of each value index at each confidence level
  #colours() {
    const names = this.model.valueNames;
    this.colours = new Uint32Array(names.length * LEVELS);
    names.forEach(([type, value], i) => {
      const [r, g, b] = i === 0 ? [255, 255, 255] : rgb(valueColour(type, value));
      for (let l = 0; l < LEVELS; l++) {
        const a = i === 0 ? 0 : 0.12 + 0.88 * (l / (LEVELS - 1));
        const mix = (c) => Math.round(255 + (c - 255) * a);
        this.colours[i * LEVELS + l] = (255 << 24) | (mix(b) << 16) | (mix(g) << 8) | mix(r);
      }
    });
  }

  setChain(chain) {
    this.model = new MatrixModel(chain);
    this.#colours();
    this.spacer.style.width = `${LABEL_W + this.model.events * CELL_W}px`;
    this.spacer.style.height = `${HEAD_H + this.model.rows * CELL_H}px`;
    this.scroller.style.height = `${Math.min(340, HEAD_H + this.model.rows * CELL_H + 16)}px`;
    this.trace = [];
    this.selected = Math.min(this.selected, this.model.events - 1);
    return this.draw();
  }

  setTrace(trace) {   // [{k, type, subject, object, saliency}]
    const col = new Map(this.model.ks.map((k, i) => [k, i]));
    this.trace = (trace || []).map((t) => ({ row: this.model.row(t.subject, t.object, t.type), col: col.get(t.k), w: t.saliency }))
      .filter((t) => t.row >= 0 && t.col !== undefined);
    this.schedule();
  }

  select(col, { scroll = true } = {}) {
    this.selected = col;
    if (scroll && col >= 0) {
      const x = LABEL_W + col * CELL_W, view = this.scroller.clientWidth;
      if (x < this.scroller.scrollLeft + LABEL_W || x + CELL_W > this.scroller.scrollLeft + view)
        this.scroller.scrollLeft = Math.max(0, x - LABEL_W - view / 3);
    }
    this.schedule();
  }

  setNow(col) { if (col !== this.now) { this.now = col; this.schedule(); } }

  scrollToRow(row) { this.scroller.scrollTop = Math.max(0, row * CELL_H - this.scroller.clientHeight / 3); }

  schedule() {
    if (this.pending || !this.model) return;
    this.pending = true;
    requestAnimationFrame(() => { this.pending = false; this.draw(); });
  }

  #hit(e) {
    if (!this.model) return null;
    const box = this.canvas.getBoundingClientRect();
    const x = e.clientX - box.left, y = e.clientY - box.top;
    if (x < LABEL_W || y < HEAD_H) return null;
    const col = Math.floor((x - LABEL_W + this.scroller.scrollLeft) / CELL_W);
    const row = Math.floor((y - HEAD_H + this.scroller.scrollTop) / CELL_H);
    return col >= 0 && col < this.model.events && row >= 0 && row < this.model.rows ? { row, col } : null;
  }

  #key(e) {
    if (!this.model || !this.model.events) return;
    const last = this.model.events - 1;
    const moves = { ArrowLeft: -1, ArrowRight: 1, Home: -Infinity, End: Infinity };
    if (e.key in moves) {
      const col = Math.max(0, Math.min(last, (this.selected < 0 ? 0 : this.selected) + moves[e.key]));
      this.select(col); this.onSelect(col); e.preventDefault();
    } else if (e.key === 'ArrowDown' || e.key === 'ArrowUp') {
      this.scroller.scrollTop += (e.key === 'ArrowDown' ? 3 : -3) * CELL_H; e.preventDefault();
    } else if (e.key === 'PageDown' || e.key === 'PageUp') {
      this.scroller.scrollTop += (e.key === 'PageDown' ? 1 : -1) * this.scroller.clientHeight; e.preventDefault();
    }
  }

  // draws the visible window; returns the milliseconds it took
  draw() {
    const t0 = performance.now();
    const m = this.model;
    const dpr = window.devicePixelRatio || 1;
    const cssW = this.scroller.clientWidth, cssH = this.scroller.clientHeight;
    const W = Math.max(1, Math.round(cssW * dpr)), H = Math.max(1, Math.round(cssH * dpr));
    const canvas = this.canvas;
    if (canvas.width !== W || canvas.height !== H) {
      canvas.width = W; canvas.height = H; canvas.style.width = `${cssW}px`; canvas.style.height = `${cssH}px`;
    }
    const ctx = canvas.getContext('2d');
    const sx = this.scroller.scrollLeft, sy = this.scroller.scrollTop;
    const c0 = Math.floor(sx / CELL_W), r0 = Math.floor(sy / CELL_H);
    const cols = Math.min(m.events - c0, Math.ceil((cssW - LABEL_W) / CELL_W) + 1);
    const rows = Math.min(m.rows - r0, Math.ceil((cssH - HEAD_H) / CELL_H) + 1);
    const ox = LABEL_W - (sx - c0 * CELL_W), oy = HEAD_H - (sy - r0 * CELL_H); // css px of the first cell

    // cells: pixels into one buffer (white where nothing is)
    const image = ctx.createImageData(W, H);
    const px = new Uint32Array(image.data.buffer);
    px.fill(0xffffffff);
    const mark = 0xff202020;
    for (let r = 0; r < rows; r++) {
      const row = r0 + r;
      const y1 = Math.max(Math.round(HEAD_H * dpr), Math.round((oy + r * CELL_H) * dpr));
      const y2 = Math.min(H, Math.round((oy + (r + 1) * CELL_H) * dpr) - (row % 3 === 2 ? 2 : 1));
      if (y2 <= y1) continue;
      const base = row * m.events;
      for (let c = 0; c < cols; c++) {
        const cell = base + c0 + c;
        const x1 = Math.max(Math.round(LABEL_W * dpr), Math.round((ox + c * CELL_W) * dpr));
        const x2 = Math.min(W, Math.round((ox + (c + 1) * CELL_W) * dpr) - 1);
        if (x2 <= x1) continue;
        const v = m.value[cell];
        const colour = v === 0 ? 0xfff4f5f7 : this.colours[v * LEVELS + Math.round(m.confidence[cell] * (LEVELS - 1))];
        for (let y = y1; y < y2; y++) px.fill(colour, y * W + x1, y * W + x2);
        if (m.changed[cell]) {   // a triangle in the top-left corner
          const s = Math.max(2, Math.round(4 * dpr));
          for (let y = 0; y < s && y1 + y < y2; y++) px.fill(mark, (y1 + y) * W + x1, (y1 + y) * W + Math.min(x2, x1 + s - y));
        }
      }
    }
    ctx.putImageData(image, 0, 0);

    ctx.save();
    ctx.scale(dpr, dpr);
    // the chosen event, the video's current event, the trace
    const colX = (col) => ox + (col - c0) * CELL_W, rowY = (row) => oy + (row - r0) * CELL_H;
    ctx.beginPath(); ctx.rect(LABEL_W, HEAD_H, cssW - LABEL_W, cssH - HEAD_H); ctx.clip();
    if (this.now >= 0) { ctx.fillStyle = 'rgba(242,169,0,0.25)'; ctx.fillRect(colX(this.now), HEAD_H, CELL_W, cssH); }
    if (this.selected >= 0) { ctx.strokeStyle = '#111'; ctx.lineWidth = 2; ctx.strokeRect(colX(this.selected) + 1, HEAD_H, CELL_W - 2, cssH); }
    for (const t of this.trace) {
      if (t.col < c0 || t.col > c0 + cols || t.row < r0 || t.row > r0 + rows) continue;
      ctx.strokeStyle = `rgba(255,193,7,${0.5 + 0.5 * Math.min(1, t.w)})`; ctx.lineWidth = 3;
      ctx.strokeRect(colX(t.col) + 1.5, rowY(t.row) + 1.5, CELL_W - 3, CELL_H - 3);
      ctx.strokeStyle = '#000'; ctx.lineWidth = 1;
      ctx.strokeRect(colX(t.col) + 0.5, rowY(t.row) + 0.5, CELL_W - 1, CELL_H - 1);
    }
    ctx.restore(); ctx.save(); ctx.scale(dpr, dpr);

    // labels: pairs on the left (one per three rows), event numbers on top
    ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, LABEL_W, cssH); ctx.fillRect(0, 0, cssW, HEAD_H);
    ctx.fillStyle = '#1d2430'; ctx.font = '10px system-ui, sans-serif'; ctx.textBaseline = 'middle';
    for (let r = 0; r < rows; r++) {
      const row = r0 + r, y = rowY(row) + CELL_H / 2;
      if (y < HEAD_H) continue;
      if (row % 3 === 0) {
        const [a, b] = m.pairs[row / 3];
        ctx.fillStyle = '#1d2430'; ctx.fillText(`${a} – ${b}`.slice(0, 30), 4, y + CELL_H);
      }
      ctx.fillStyle = '#5d6778'; ctx.fillText(TYPES[row % 3], LABEL_W - 44, y);
    }
    ctx.textAlign = 'center';
    for (let c = 0; c < cols; c++) {
      const col = c0 + c, x = colX(col) + CELL_W / 2;
      if (x < LABEL_W) continue;
      if (m.events <= 40 || col % 5 === 0 || col === this.selected) {
        ctx.fillStyle = col === this.selected ? '#000' : '#5d6778'; ctx.fillText(String(m.ks[col]), x, HEAD_H / 2);
      }
    }
    ctx.restore();
    this.lastDrawMs = performance.now() - t0;
    return this.lastDrawMs;
  }
}

export function legend(element) {
  element.replaceChildren(...TYPES.flatMap((type) => Object.keys(VALUES[type]).filter((v) => v !== 'UNK').map((v) => {
    const span = document.createElement('span');
    const i = document.createElement('i'); i.style.background = valueColour(type, v);
    span.append(i, `${type} ${v}`); return span;
  })), Object.assign(document.createElement('span'), { textContent: '◤ changed · outlined: explanation trace · opacity: confidence' }));
}
