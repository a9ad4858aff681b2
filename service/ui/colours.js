// Stable colours: one per primitive (idle grey), one per relation value, one per track.

const PRIMITIVES = ['approach', 'grasp', 'lift', 'move', 'place', 'release', 'retreat', 'push', 'tilt', 'pour',
  'cut', 'insert', 'remove', 'open', 'close', 'stir', 'position', 'screw', 'unscrew', 'press'];
const PALETTE = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf', '#8c564b', '#e377c2',
  '#bcbd22', '#3b4cc0', '#7f3c8d', '#11a579', '#e73f74', '#3969ac', '#f2b701', '#80ba5a', '#008695',
  '#cf1c90', '#4b4b8f', '#a5aa99'];
export const IDLE = '#b9bec7';

function hash(s) { let h = 0; for (const c of s) h = (h * 31 + c.charCodeAt(0)) | 0; return Math.abs(h); }

export function primitiveColour(p) {
  if (!p || p === 'idle') return IDLE;
  const i = PRIMITIVES.indexOf(p);
  return PALETTE[(i >= 0 ? i : hash(p)) % PALETTE.length];
}

// relation values: contact, ssr and dsr each a hue family, UNK pale
export const VALUES = {
  contact: { T: '#c62828', N: '#90a4ae', UNK: '#eceff1' },
  ssr: { inside: '#4a148c', on: '#1565c0', above: '#26a69a', below: '#8d6e63', around: '#ef6c00', none: '#cfd8dc', UNK: '#eceff1' },
  dsr: { getting_close: '#e65100', moving_apart: '#2e7d32', stable: '#b0bec5', halting_together: '#6a1b9a',
         moving_together: '#ad1457', fixed_moving_together: '#283593', UNK: '#eceff1' },
};

export function valueColour(type, value) {
  const family = VALUES[type] || {};
  return family[value] || family[String(value).toUpperCase()] || `hsl(${hash(`${type}:${value}`) % 360} 55% 45%)`;
}

export function trackColour(id) { return PALETTE[hash(String(id)) % PALETTE.length]; }
export const TEXT_ON = (colour) => (colour === IDLE ? '#222' : '#fff');
