// The input with overlays, synchronised with the events.
//
// What is drawn is what perception saw (the answer's `detections`, POST /v1/infer?detections=true:
// every detection with the track id that names its object in the chain) and the event chain:
// - a video: the video itself, with the boxes, track ids and hand keypoints of the frame shown
//   over it, and lines between the boxes of the pairs whose relation at the current event is a
//   contact or a static spatial relation;
// - detections JSON: the same drawn on a blank canvas of the document's width and height;
// - an esec/1 chain: a schematic of the current event (objects on a circle, since a chain holds
//   no positions; lines for contacts and static relations).
// The player reports where it is in event units (event k + the share of the way to event k+1) so
// the timeline's cursor follows the video.

import { trackColour, valueColour } from './colours.js';

const SPATIAL = new Set(['inside', 'on', 'above', 'below', 'around']);
const shown = (r) => (r.type === 'contact' && r.value === 'T') || (r.type === 'ssr' && SPATIAL.has(r.value));

export class Player {
  constructor({ video, canvas, scrub, play, position, note }, { onEvent = () => {}, onPosition = () => {} } = {}) {
    Object.assign(this, { video, canvas, scrub, play, position, note, onEvent, onPosition });
    this.kind = null; this.chain = null; this.col = -1; this.timer = null; this.labelOf = () => ''; this.frames = null;
    scrub.addEventListener('input', () => this.#seek(Number(scrub.value)));
    play.addEventListener('click', () => this.toggle());
    video.addEventListener('timeupdate', () => this.#fromVideo());
    video.addEventListener('seeked', () => this.#fromVideo());
    video.addEventListener('loadedmetadata', () => { this.#size(video.videoWidth, video.videoHeight); this.#fromVideo(); });
    video.addEventListener('play', () => this.#follow());
    video.addEventListener('ended', () => { this.play.textContent = 'Play'; });
    video.addEventListener('error', () => {   // a codec this browser lacks: what was seen, without the picture
      if (this.kind !== 'video') return;
      const why = `This browser cannot play the video (${video.error?.message || 'unsupported codec'}); `, col = this.col;
      this.load(this.seen ? { kind: 'detections', document: this.seen } : { kind: 'chain' }, this.chain, this.labelOf);
      this.note.textContent = why + this.note.textContent;
      if (col >= 0) this.showEvent(col);   // where the page was: the event selected
    });
  }

  // source: {kind: 'video', url, detections?} | {kind: 'detections', document} | {kind: 'chain'}; chain: esec/1
  load(source, chain, labelOf) {
    this.stop();
    this.kind = source.kind; this.chain = chain; this.labelOf = labelOf || (() => '');
    this.events = chain.events || [];
    this.seen = source.kind === 'video' ? source.detections : source.kind === 'detections' ? source.document : null;
    this.frames = null;
    this.video.hidden = source.kind !== 'video';
    if (source.kind !== 'video') { this.video.removeAttribute('src'); this.video.load(); }
    if (this.seen) this.#frames(this.seen);
    if (source.kind === 'video') {
      this.fps = this.seen?.fps || chain.fps || 30;
      this.video.src = source.url;
      this.scrub.max = '1000'; this.scrub.step = '1';
      this.note.textContent = this.seen
        ? 'Video with what perception saw: boxes, track ids, hand keypoints; lines join the pairs in contact or in a static relation at the current event.'
        : 'Video: the current event\'s relations are listed over it (the answer holds no detections).';
    } else if (source.kind === 'detections') {
      this.scrub.max = String(Math.max(0, this.frames.length - 1)); this.scrub.step = '1';
      this.note.textContent = 'Detections as perceived: boxes, tracks (recent path), keypoints; lines join the pairs in contact or in a static relation at the current event.';
      this.#seek(0);
    } else {
      this.#size(640, 300);
      this.scrub.max = String(Math.max(0, this.events.length - 1)); this.scrub.step = '1';
      this.note.textContent = 'Event chain: a schematic of each event (a chain holds no positions); lines for contacts and static relations, opacity by confidence.';
      this.#seek(0);
    }
  }

  #frames(doc) {
    this.frames = [...doc.frames].sort((a, b) => a.frame - b.frame);
    this.frameNumbers = this.frames.map((f) => f.frame);
    this.frameIndex = new Map(this.frames.map((f, i) => [f.frame, i]));
    this.fps = doc.fps || 30;
    this.#size(doc.width, doc.height);
  }

  // the last frame at or before frame number n (binary search: the video asks at every repaint)
  #frameAt(n) {
    let lo = 0, hi = this.frameNumbers.length - 1;
    if (hi < 0 || n < this.frameNumbers[0]) return 0;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (this.frameNumbers[mid] <= n) lo = mid; else hi = mid - 1; }
    return lo;
  }

  // where the player is in event units: col + the share of the way to the next event, by `at(e)`
  // (an event's time, frame or index) of the position `x`; `end` closes the last event's stretch
  #report(x, at, end) {
    const n = this.events.length;
    if (!n) return;
    const col = this.eventAtBy(x, at), a = at(this.events[col], col);
    const b = col + 1 < n ? at(this.events[col + 1], col + 1) : end;
    const share = x < a ? 0 : b > a ? Math.min(1, (x - a) / (b - a)) : 0;
    this.onPosition(col + share, n);
  }

  eventAtBy(x, at) {
    let col = 0;
    for (let i = 0; i < this.events.length; i++) if (at(this.events[i], i) <= x + 1e-6) col = i;
    return col;
  }

  #size(w, h) { if (w && h) { this.canvas.width = w; this.canvas.height = h; } }

  eventAt(frame) { return this.eventAtBy(frame, (e, i) => e.frame ?? i); }

  #time(e, i) { return e.time ?? (e.frame !== undefined ? e.frame / this.fps : i); }

  // jump to an event (from the timeline or the matrix): the video seeks to its time
  showEvent(col) {
    const e = this.events[col];
    if (!e) return;
    if (this.kind === 'video') {
      const t = this.#time(e, col);
      if (Number.isFinite(t) && Math.abs(this.video.currentTime - t) > 1e-3) this.video.currentTime = t;
      this.#setEvent(col, true);
    } else if (this.kind === 'detections') {
      const i = this.frameIndex.get(e.frame) ?? this.#frameAt(e.frame ?? 0);
      this.scrub.value = String(i); this.#drawFrame(i, true);
    } else { this.scrub.value = String(col); this.#drawSchematic(col, true); }
  }

  #seek(v) {
    if (this.kind === 'video') {
      if (this.video.duration) this.video.currentTime = (v / 1000) * this.video.duration;
    } else if (this.kind === 'detections') this.#drawFrame(v, true);
    else if (this.kind === 'chain') this.#drawSchematic(v, true);
  }

  toggle() {
    if (this.kind === 'video') {
      if (this.video.paused) { this.video.play(); this.play.textContent = 'Pause'; } else { this.video.pause(); this.play.textContent = 'Play'; }
      return;
    }
    if (this.timer) { this.stop(); return; }
    this.play.textContent = 'Pause';
    const step = this.kind === 'detections' ? 1000 / Math.min(this.fps, 30) : 700;
    this.timer = setInterval(() => {
      const v = Number(this.scrub.value) + 1;
      if (v > Number(this.scrub.max)) { this.stop(); return; }
      this.scrub.value = String(v); this.#seek(v);
    }, step);
  }

  stop() {
    if (this.timer) clearInterval(this.timer);
    this.timer = null; this.play.textContent = 'Play';
    if (!this.video.paused) this.video.pause();
  }

  // while the video plays, the overlay follows every repaint (timeupdate comes only a few times a second)
  #follow() {
    const step = () => { if (this.kind !== 'video' || this.video.paused || this.video.ended) return; this.#fromVideo(); requestAnimationFrame(step); };
    requestAnimationFrame(step);
  }

  #setEvent(col, notify) {
    const changed = col !== this.col;
    this.col = col;
    if (changed && notify) this.onEvent(col);
  }

  #fromVideo() {
    if (this.kind !== 'video') return;
    const t = this.video.currentTime, d = this.video.duration || 0;
    if (d) this.scrub.value = String(Math.round((t / d) * 1000));
    const time = (e, i) => this.#time(e, i);
    const col = this.eventAtBy(t, time);
    this.#report(t, time, d || t);
    if (this.frames) {
      const i = this.#frameAt(Math.round(t * this.fps + 1e-6));
      this.position.textContent = `${t.toFixed(2)} s · frame ${this.frames[i]?.frame ?? '—'} · event ${this.events[col]?.k ?? '—'}`;
      this.#setEvent(col, true);
      this.#drawFrame(i, false, col, true);
      return;
    }
    this.position.textContent = `${t.toFixed(2)} s · event ${this.events[col]?.k ?? '—'}`;
    this.#setEvent(col, true);
    this.#drawVideoOverlay(col);
  }

  #drawVideoOverlay(col) {
    const ctx = this.canvas.getContext('2d');
    const w = this.canvas.width, h = this.canvas.height;
    ctx.clearRect(0, 0, w, h);
    const e = this.events[col];
    if (!e) return;
    const prev = new Map((this.events[col - 1]?.relations || []).map((r) => [`${r.type}|${r.subject}|${r.object}`, r.value]));
    const lines = (e.relations || []).filter((r) => prev.get(`${r.type}|${r.subject}|${r.object}`) !== r.value || shown(r)).slice(0, 10);
    const size = Math.max(11, Math.round(h / 32));
    ctx.font = `${size}px system-ui, sans-serif`;
    const head = `event ${e.k} · ${this.labelOf(col)}`;
    const width = Math.max(ctx.measureText(head).width, ...lines.map((r) => ctx.measureText(text(r)).width)) + 16;
    ctx.fillStyle = 'rgba(0,0,0,0.6)'; ctx.fillRect(6, 6, width, (lines.length + 1) * (size + 4) + 8);
    ctx.fillStyle = '#fff'; ctx.fillText(head, 14, 10 + size);
    lines.forEach((r, i) => { ctx.fillStyle = prev.get(`${r.type}|${r.subject}|${r.object}`) !== r.value ? '#ffd54f' : '#e0e0e0'; ctx.fillText(text(r), 14, 10 + (i + 2) * (size + 4)); });
  }

  // the boxes, tracks, keypoints and relation lines of frame i: over the video, or on a blank canvas
  #drawFrame(i, notify, col = null, over = false) {
    const f = this.frames[i];
    if (!f) return;
    if (col === null) {
      col = this.eventAt(f.frame);
      this.position.textContent = `frame ${f.frame} · event ${this.events[col]?.k ?? '—'}`;
      this.#setEvent(col, notify);
      this.#report(f.frame, (e, j) => e.frame ?? j, this.frameNumbers.at(-1) + 1);
    }
    const ctx = this.canvas.getContext('2d');
    const w = this.canvas.width, h = this.canvas.height;
    if (over) ctx.clearRect(0, 0, w, h); else { ctx.fillStyle = '#1b1f27'; ctx.fillRect(0, 0, w, h); }
    const lw = Math.max(1.5, w / 400), size = Math.max(11, Math.round(h / 36));
    ctx.font = `${size}px system-ui, sans-serif`;
    // recent paths of the tracks
    const paths = new Map();
    for (const g of this.frames.slice(Math.max(0, i - 20), i + 1)) {
      for (const d of g.detections) if (d.track) {
        const [x1, y1, x2, y2] = d.box;
        if (!paths.has(d.track)) paths.set(d.track, []);
        paths.get(d.track).push([(x1 + x2) / 2, (y1 + y2) / 2]);
      }
    }
    for (const [track, pts] of paths) {
      ctx.strokeStyle = trackColour(track); ctx.globalAlpha = 0.5; ctx.lineWidth = lw; ctx.beginPath();
      pts.forEach(([x, y], j) => (j ? ctx.lineTo(x, y) : ctx.moveTo(x, y))); ctx.stroke();
    }
    ctx.globalAlpha = 1;
    const centre = new Map();
    let keypoints = 0, lines = 0;
    for (const d of f.detections) {
      const [x1, y1, x2, y2] = d.box, c = trackColour(d.track || d.category);
      if (d.track) centre.set(d.track, [(x1 + x2) / 2, (y1 + y2) / 2]);
      ctx.strokeStyle = c; ctx.lineWidth = lw; ctx.strokeRect(x1, y1, x2 - x1, y2 - y1);
      const name = `${d.track || d.category} ${d.score !== undefined ? d.score.toFixed(2) : ''}`;
      ctx.fillStyle = c; ctx.fillRect(x1, Math.max(0, y1 - size - 4), ctx.measureText(name).width + 8, size + 4);
      ctx.fillStyle = '#fff'; ctx.fillText(name, x1 + 4, Math.max(size, y1 - 4));
      for (const [x, y, s] of d.keypoints || []) {
        ctx.fillStyle = `rgba(255,235,59,${Math.max(0.3, s ?? 1)})`; ctx.beginPath(); ctx.arc(x, y, lw * 1.5, 0, 7); ctx.fill();
        keypoints++;
      }
    }
    const e = this.events[col];
    for (const r of (e?.relations || []).filter(shown)) {
      const a = centre.get(r.subject), b = centre.get(r.object);
      if (!a || !b) continue;
      relationLine(ctx, a, b, r, lw, size); lines++;
    }
    const head = `event ${e?.k ?? '—'} · ${this.labelOf(col)}`;
    if (over) { ctx.fillStyle = 'rgba(0,0,0,0.55)'; ctx.fillRect(0, h - size - 12, ctx.measureText(head).width + 16, size + 12); }
    ctx.fillStyle = '#fff'; ctx.fillText(head, 8, h - 8);
    // what is drawn, for whoever checks it (a test, a screen reader's description)
    Object.assign(this.canvas.dataset, { frame: f.frame, boxes: f.detections.length, keypoints, lines });
    this.canvas.setAttribute('aria-label', `Frame ${f.frame}: ${f.detections.length} boxes, ${keypoints} hand keypoints, ${lines} relation lines; ${head}`);
  }

  #drawSchematic(col, notify) {
    const e = this.events[col];
    this.position.textContent = `event ${e?.k ?? '—'}`;
    this.#setEvent(col, notify);
    this.#report(col, (_, j) => j, this.events.length);
    const ctx = this.canvas.getContext('2d');
    const w = this.canvas.width, h = this.canvas.height;
    ctx.fillStyle = '#1b1f27'; ctx.fillRect(0, 0, w, h);
    const objects = (this.chain.objects || []).map((o) => o.id);
    const r0 = Math.min(w, h) * 0.38, cx = w / 2, cy = h / 2 + 6;
    const at = new Map(objects.map((id, i) => [id, [cx + r0 * 1.5 * Math.cos((2 * Math.PI * i) / objects.length - Math.PI / 2),
      cy + r0 * Math.sin((2 * Math.PI * i) / objects.length - Math.PI / 2)]]));
    ctx.font = '12px system-ui, sans-serif';
    for (const r of (e?.relations || []).filter(shown)) relationLine(ctx, at.get(r.subject), at.get(r.object), r, 2, 12);
    for (const [id, [x, y]] of at) {
      ctx.fillStyle = trackColour(id); ctx.beginPath(); ctx.arc(x, y, 7, 0, 7); ctx.fill();
      ctx.fillStyle = '#fff'; ctx.fillText(id, x + 10, y + 4);
    }
    ctx.fillText(`event ${e?.k ?? '—'} · ${this.labelOf(col)}`, 8, 18);
  }
}

const text = (r) => `${r.type}(${r.subject}, ${r.object}) = ${r.value}  ${(+r.confidence).toFixed(2)}`;

function relationLine(ctx, a, b, r, lw, size) {
  if (!a || !b) return;
  ctx.globalAlpha = Math.max(0.25, r.confidence ?? 1);
  ctx.strokeStyle = valueColour(r.type, r.value); ctx.lineWidth = lw * (r.type === 'contact' ? 2 : 1);
  ctx.setLineDash(r.type === 'contact' ? [] : [6, 4]);
  ctx.beginPath(); ctx.moveTo(...a); ctx.lineTo(...b); ctx.stroke(); ctx.setLineDash([]);
  ctx.fillStyle = '#fff'; ctx.font = `${Math.round(size * 0.9)}px system-ui, sans-serif`;
  const t = r.type === 'contact' ? 'contact' : r.value, off = r.type === 'contact' ? -4 : size;
  ctx.fillText(t, (a[0] + b[0]) / 2 + 4, (a[1] + b[1]) / 2 + off);
  ctx.globalAlpha = 1;
}
