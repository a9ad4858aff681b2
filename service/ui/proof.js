// The proof tree: every node a ground atom with the rule (file:line, its text) that derived it,
// down to the input facts with their confidences; shared (met again) and cut nodes marked.
// Children are made when a node is first opened, so a 250-node proof costs what is visible.

const el = (tag, props = {}, ...children) => { const e = Object.assign(document.createElement(tag), props); e.append(...children); return e; };
const MAKE = new WeakMap();   // a closed node -> makes its children (toggle events come late)
const badge = (cls, text, title) => el('span', { className: `badge ${cls}`, textContent: text, title });

export function countNodes(node) {
  let n = 0; const stack = [node];
  while (stack.length) { const x = stack.pop(); if (!x) continue; n++; for (const c of x.children || []) stack.push(c); }
  return n;
}

function head(node, onRule) {
  const parts = [];
  if (node.negative) parts.push(badge('neg', 'not', 'a negative literal that held'));
  parts.push(el('span', { className: 'atom', textContent: node.atom }));
  if (node.input) {
    const i = node.input;
    const extra = Object.entries(i).map(([k, v]) => `${k}=${typeof v === 'number' ? +v.toFixed(3) : v}`).join(' ');
    parts.push(badge('input', `input ${extra}`, 'a fact of the request, as sent'));
  }
  if (node.shared) parts.push(badge('shared', 'shared', 'met again above: expanded where first met'));
  if (node.cut) parts.push(badge('cut', 'cut', 'the tree was cut here (depth or node limit)'));
  if (node.rule) {
    const loc = el('button', { type: 'button', className: 'rule-loc', textContent: node.rule, title: 'open the rule in the editor' });
    loc.addEventListener('click', (e) => { e.preventDefault(); e.stopPropagation(); onRule(node.rule); });
    parts.push(loc);
  }
  return parts;
}

function render(node, depth, open, onRule) {
  const children = node.children || [];
  if (!children.length) {
    const leaf = el('div', { className: 'leaf' }, ...head(node, onRule));
    leaf.dataset.testid = 'proof-node';
    if (node.text) leaf.append(el('code', { className: 'rule-text', textContent: node.text }));
    return leaf;
  }
  const details = el('details');   // native disclosure: Tab to a node, Enter or Space opens it
  const summary = el('summary', {}, ...head(node, onRule), el('span', { className: 'muted', textContent: ` (${children.length})` }));
  summary.dataset.testid = 'proof-node';
  details.append(summary);
  if (node.text) details.append(el('code', { className: 'rule-text', textContent: node.text }));
  let made = false;
  const make = () => {
    if (made) return; made = true;
    const group = el('div');
    group.append(...children.map((c) => render(c, depth + 1, open, onRule)));
    details.append(group);
  };
  details.addEventListener('toggle', () => { if (details.open) make(); });
  MAKE.set(details, make);
  if (depth < open) { details.open = true; make(); }
  return details;
}

export function drawProof(element, proof, { open = 2, onRule = () => {} } = {}) {
  element.replaceChildren();
  if (!proof) { element.textContent = 'No proof for this decision.'; return 0; }
  element.append(render(proof, 0, open, onRule));
  return countNodes(proof);
}

// open every node (children made on the way down) in slices of about 8 ms, so that the page
// keeps drawing frames while a large tree opens
export async function expandAll(element) {
  let start = performance.now();
  for (;;) {
    const closed = [...element.querySelectorAll('details:not([open])')];
    if (!closed.length) return;
    for (const d of closed) {
      d.open = true; MAKE.get(d)?.();
      if (performance.now() - start > 8) { await new Promise(requestAnimationFrame); start = performance.now(); }
    }
  }
}

export function collapseAll(element) {
  for (const d of element.querySelectorAll('details[open]')) d.open = false;
}
