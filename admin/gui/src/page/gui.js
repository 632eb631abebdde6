// The mca gui page: builds the widgets of the served layout and feeds them from the event
// stream. Every buffer has a fixed size (plots keep window_s x rate_hz samples, logs `length`
// entries), so a page left open does not grow.
'use strict';

const token = new URLSearchParams(location.search).get('token');
const grid = document.getElementById('grid');
const statusEl = document.getElementById('status');
const COLORS = ['#2563eb', '#dc2626', '#16a34a', '#d97706', '#7c3aed', '#0891b2', '#db2777', '#65a30d', '#475569', '#ea580c', '#4f46e5', '#0d9488'];

// What the browser tests read.
const gui = (window.mcaGui = { frames: 0, layoutVersion: -1, last: null, widgets: [], status: null });
let layout = null;
let dirty = false;

function el(tag, attrs, parent) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === 'text') e.textContent = v; else e.setAttribute(k, v);
  }
  if (parent) parent.appendChild(e);
  return e;
}

function fmt(v, digits) {
  if (v === null || v === undefined || Number.isNaN(v)) return '–';
  if (Number.isInteger(v) && Math.abs(v) < 1e9) return String(v);
  return v.toFixed(digits);
}

function sigName(i) { return layout.signals[i] ? layout.signals[i].short : '?'; }
function legendName(w, i) {
  const s = sigName(i);
  return w.strip && s.startsWith(w.strip) ? s.slice(w.strip.length) : s;
}

// A canvas sized to its box in device pixels; returns the 2-D context in CSS pixels.
function fit(canvas, h) {
  const ratio = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 300;
  if (canvas.width !== Math.round(w * ratio) || canvas.height !== Math.round(h * ratio)) {
    canvas.width = Math.round(w * ratio);
    canvas.height = Math.round(h * ratio);
    canvas.style.height = h + 'px';
  }
  const c = canvas.getContext('2d');
  c.setTransform(ratio, 0, 0, ratio, 0, 0);
  c.clearRect(0, 0, w, h);
  return [c, w, h];
}

function range(w, lo, hi) {
  let min = w.min ?? lo, max = w.max ?? hi;
  if (!(max > min)) { min = (min || 0) - 1; max = (max || 0) + 1; }
  return [min, max];
}

function axes(c, x0, y0, x1, y1, min, max) {
  c.strokeStyle = '#d8dce3'; c.fillStyle = '#6b7280'; c.font = '10px system-ui, sans-serif';
  c.lineWidth = 1;
  for (let k = 0; k <= 4; k++) {
    const y = y1 - (k / 4) * (y1 - y0);
    c.beginPath(); c.moveTo(x0, y + 0.5); c.lineTo(x1, y + 0.5); c.stroke();
    c.fillText(fmt(min + (k / 4) * (max - min), 2), 2, y + 3);
  }
}

// ---- widgets: each has push(frame) and draw() ----

function plot(w, b, card) {
  const canvas = el('canvas', {}, card);
  const legend = el('div', { class: 'legend' }, card);
  b.signals.forEach((s, k) => {
    const item = el('span', {}, legend);
    el('i', { style: 'background:' + COLORS[k % COLORS.length] }, item);
    item.appendChild(document.createTextNode(legendName(w, s)));
  });
  const cap = Math.ceil(w.window_s * layout.page.rate_hz) + 2;
  const t = new Float64Array(cap);
  const ys = b.signals.map(() => new Float64Array(cap));
  let head = 0, n = 0;
  return {
    kind: 'plot', count: () => n, capacity: cap,
    push(f) {
      t[head] = f.t;
      b.signals.forEach((s, k) => { const v = f.v[s]; ys[k][head] = v === null || v === undefined ? NaN : v; });
      head = (head + 1) % cap; n = Math.min(n + 1, cap);
    },
    draw() {
      const [c, W, H] = fit(canvas, 170);
      if (n === 0) return;
      let lo = Infinity, hi = -Infinity;
      for (const y of ys) for (let i = 0; i < n; i++) if (!Number.isNaN(y[i])) { lo = Math.min(lo, y[i]); hi = Math.max(hi, y[i]); }
      const [min, max] = range(w, lo === Infinity ? 0 : lo, hi === -Infinity ? 1 : hi);
      const x0 = 34, x1 = W - 4, y0 = 4, y1 = H - 14;
      axes(c, x0, y0, x1, y1, min, max);
      const tEnd = t[(head - 1 + cap) % cap], tStart = tEnd - w.window_s;
      c.fillText('-' + w.window_s + ' s', x0, H - 2); c.fillText('now', x1 - 18, H - 2);
      const X = (tt) => x0 + ((tt - tStart) / w.window_s) * (x1 - x0);
      const Y = (v) => y1 - ((Math.min(Math.max(v, min), max) - min) / (max - min)) * (y1 - y0);
      ys.forEach((y, k) => {
        c.strokeStyle = COLORS[k % COLORS.length]; c.lineWidth = 1.5; c.beginPath();
        let pen = false;
        for (let i = 0; i < n; i++) {
          const j = (head - n + i + cap) % cap;
          if (Number.isNaN(y[j]) || t[j] < tStart) { pen = false; continue; }
          if (pen) c.lineTo(X(t[j]), Y(y[j])); else c.moveTo(X(t[j]), Y(y[j]));
          pen = true;
        }
        c.stroke();
      });
    },
  };
}

function bars(w, b, card) {
  const canvas = el('canvas', {}, card);
  let vals = [];
  return {
    kind: 'bars',
    push(f) { vals = b.signals.map((s) => f.v[s]); },
    draw() {
      const rowH = 18, H = Math.max(40, b.signals.length * rowH + 8);
      const [c, W] = fit(canvas, H);
      const [min, max] = range(w, 0, Math.max(1e-9, ...vals.filter((v) => v !== null)));
      const labelW = Math.min(150, W * 0.4), x0 = labelW + 4, x1 = W - 50;
      c.font = '11px system-ui, sans-serif'; c.textBaseline = 'middle';
      b.signals.forEach((s, k) => {
        const y = 4 + k * rowH, v = vals[k];
        c.fillStyle = '#374151'; c.fillText(legendName(w, s).slice(0, 24), 2, y + rowH / 2);
        c.fillStyle = '#eef0f3'; c.fillRect(x0, y + 2, x1 - x0, rowH - 4);
        if (v !== null && v !== undefined) {
          const frac = Math.min(Math.max((v - min) / (max - min), 0), 1);
          c.fillStyle = COLORS[k % COLORS.length]; c.fillRect(x0, y + 2, frac * (x1 - x0), rowH - 4);
        }
        c.fillStyle = '#1d2330'; c.fillText(fmt(v, 3), x1 + 4, y + rowH / 2);
      });
    },
  };
}

function label(w, x, extras) {
  if (x === null || x === undefined) return '–';
  // Labels name enumerated values, which are whole numbers; 0.1 is not label "0".
  const key = String(x);
  if (Number.isInteger(x) && w.labels && w.labels[key] !== undefined) return w.labels[key];
  if (Number.isInteger(x) && extras.descriptions && extras.descriptions[key] !== undefined) return key + ': ' + extras.descriptions[key];
  return fmt(x, w.digits) + (w.unit ? ' ' + w.unit : '');
}

function numeric(w, b, card, extras) {
  const table = el('table', { class: 'num' }, card);
  const cells = b.signals.map((s) => {
    const tr = el('tr', {}, table);
    el('td', { class: 'l', text: legendName(w, s) }, tr);
    return el('td', { class: 'v', 'data-signal': layout.signals[s].name }, tr);
  });
  let vals = [];
  return {
    kind: 'numeric',
    push(f) { vals = b.signals.map((s) => f.v[s]); },
    draw() {
      cells.forEach((td, k) => {
        const text = label(w, vals[k], extras);
        td.textContent = text;
        td.classList.toggle('long', text.length > 24);
      });
    },
  };
}

function lamp(w, b, card) {
  const box = el('div', { class: 'lamps' }, card);
  const lamps = b.signals.map((s) => {
    const d = el('div', { class: 'lamp', 'data-signal': layout.signals[s].name }, box);
    el('span', {}, d);
    d.appendChild(document.createTextNode(legendName(w, s)));
    return d;
  });
  let vals = [];
  return {
    kind: 'lamp',
    push(f) { vals = b.signals.map((s) => f.v[s]); },
    draw() { lamps.forEach((d, k) => d.classList.toggle('on', vals[k] !== null && vals[k] > w.on_above)); },
  };
}

function log(w, b, card, extras) {
  const list = el('ol', { class: 'log' }, card);
  let lastSeq, entries = [], changed = false;
  return {
    kind: 'log', count: () => entries.length,
    push(f) {
      const seq = f.v[b.seq], v = f.v[b.signals[0]];
      if (seq === null || seq === undefined) return;
      if (lastSeq !== undefined && seq !== lastSeq) {
        entries.unshift([f.t, label(w, v, extras)]);
        if (entries.length > w.length) entries.length = w.length;
        changed = true;
      }
      lastSeq = seq;
    },
    draw() {
      if (!changed) return;
      changed = false;
      list.textContent = '';
      for (const [t, text] of entries) { const li = el('li', {}, list); el('b', { text: t.toFixed(1) + ' s' }, li); li.appendChild(document.createTextNode(text)); }
    },
  };
}

async function control(index, value, reply) {
  reply.className = 'reply'; reply.textContent = '…';
  const headers = { 'Content-Type': 'application/json', 'X-MCA-GUI': '1' };
  if (token) headers['X-MCA-Token'] = token;
  try {
    const r = await fetch('/api/control', { method: 'POST', headers, body: JSON.stringify({ widget: index, value }) });
    const a = await r.json();
    if (!a.ok) { reply.className = 'reply bad'; reply.textContent = a.error; return; }
    reply.textContent = a.answer !== undefined ? a.answer : a.set + ' = ' + JSON.stringify(a.value);
  } catch (e) { reply.className = 'reply bad'; reply.textContent = String(e); }
}

function slider(w, b, card, extras, index) {
  const row = el('div', { class: 'ctl' }, card);
  const input = el('input', { type: 'range', min: w.min, max: w.max, step: w.step ?? (w.max - w.min) / 100 }, row);
  const out = el('output', {}, row);
  const reply = el('div', { class: 'reply' }, card);
  let current = null, dragging = false;
  input.addEventListener('input', () => { dragging = true; out.textContent = fmt(Number(input.value), w.digits); });
  input.addEventListener('change', async () => { await control(index, Number(input.value), reply); dragging = false; });
  return {
    kind: 'slider', input,
    push(f) { if (b.param !== null && b.param !== undefined) current = f.v[b.param]; },
    draw() {
      if (dragging || current === null || current === undefined) return;
      input.value = current; out.textContent = fmt(current, w.digits) + (w.unit ? ' ' + w.unit : '');
    },
  };
}

function button(w, b, card, extras, index) {
  const btn = el('button', { text: w.title || w.text || 'set' }, card);
  // Red for what stops the robot, blue for everything else.
  if (!/stop/i.test(w.text || w.value || '')) btn.className = 'plain';
  const reply = el('div', { class: 'reply' }, card);
  btn.addEventListener('click', () => control(index, null, reply));
  return { kind: 'button', button: btn, push() {}, draw() {} };
}

function heat(v) {
  // white -> blue -> red -> yellow
  const stops = [[255, 255, 255], [59, 130, 246], [220, 38, 38], [250, 204, 21]];
  const x = Math.min(Math.max(v, 0), 1) * (stops.length - 1), i = Math.min(Math.floor(x), stops.length - 2), f = x - i;
  const c = stops[i].map((a, k) => Math.round(a + (stops[i + 1][k] - a) * f));
  return 'rgb(' + c.join(',') + ')';
}

function heatmap(w, b, card, extras) {
  const canvas = el('canvas', { class: 'pad' }, card);
  let vals = [], contacts = [];
  return {
    kind: 'heatmap', lit: () => vals.filter((v) => v > 0).length, contacts: () => contacts.length,
    push(f) {
      vals = b.frame.map((s) => f.v[s] ?? 0);
      contacts = b.contacts.filter((c) => f.v[c.valid] > 0.5).map((c) => [f.v[c.x], f.v[c.y], c.pressure !== null ? f.v[c.pressure] : 0.5]);
    },
    draw() {
      const W0 = canvas.clientWidth || 320, cell = W0 / w.cols, H = cell * w.rows;
      const [c] = fit(canvas, H);
      const max = w.max ?? 4095;
      for (let r = 0; r < w.rows; r++) for (let k = 0; k < w.cols; k++) {
        c.fillStyle = heat((vals[r * w.cols + k] || 0) / max);
        c.fillRect(k * cell, r * cell, cell - 1, cell - 1);
      }
      // DFA fields: mm from the sensor's lower-left corner, y up (mca-language's frame).
      const mm = cell / w.pitch_mm, heightMm = w.rows * w.pitch_mm;
      c.font = '10px system-ui, sans-serif'; c.textBaseline = 'top';
      for (const fl of extras.fields || []) {
        const x = fl.x * mm, y = (heightMm - fl.y - fl.size) * mm, s = fl.size * mm;
        c.strokeStyle = '#111827'; c.setLineDash([4, 3]); c.lineWidth = 1; c.strokeRect(x + 0.5, y + 0.5, s - 1, s - 1); c.setLineDash([]);
        c.fillStyle = '#111827'; c.fillText(fl.label, x + 3, y + 3, s - 6);
      }
      // Contacts: cells from the centre of cell (0, 0).
      for (const [x, y, p] of contacts) {
        c.beginPath(); c.arc((x + 0.5) * cell, (y + 0.5) * cell, cell * (0.4 + p), 0, 2 * Math.PI);
        c.strokeStyle = '#065f46'; c.lineWidth = 2.5; c.stroke();
      }
    },
  };
}

function graph(w, b, card) {
  const holder = el('div', {}, card);
  let drawn = false;
  async function load() {
    try {
      const g = await (await fetch('/api/graph')).json();
      if (g.ok === false) { holder.textContent = g.error; return; }
      render(g); drawn = true;
    } catch (e) { holder.textContent = String(e); }
  }
  function render(g) {
    const parts = g.parts.map((p) => p.name), boxW = 190, boxH = 22, gapX = 80, top = 26;
    const pos = {};
    const byPart = parts.map((p) => g.modules.filter((m) => m.part === p));
    const rows = Math.max(1, ...byPart.map((ms) => ms.length));
    const W = parts.length * (boxW + gapX) + 20, H = top + rows * (boxH + 14) + 10;
    const ns = 'http://www.w3.org/2000/svg';
    const svg = document.createElementNS(ns, 'svg');
    svg.setAttribute('viewBox', `0 0 ${W} ${H}`); svg.setAttribute('width', '100%');
    svg.innerHTML = '<defs><marker id="arrow" viewBox="0 0 8 8" refX="8" refY="4" markerWidth="6" markerHeight="6" orient="auto"><path d="M0,0 L8,4 L0,8 z" fill="#64748b"/></marker></defs>';
    const add = (tag, attrs, text) => { const e = document.createElementNS(ns, tag); for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v); if (text) e.textContent = text; svg.appendChild(e); return e; };
    byPart.forEach((ms, pi) => {
      const x = 10 + pi * (boxW + gapX), state = g.parts[pi].state || '';
      add('rect', { x: x - 6, y: 4, width: boxW + 12, height: H - 8, rx: 6, fill: '#f8fafc', stroke: state === 'running' ? '#16a34a' : '#dc2626' });
      add('text', { x: x, y: 18, 'font-weight': 600 }, g.parts[pi].name + ' · ' + state);
      ms.forEach((m, mi) => {
        const y = top + mi * (boxH + 14);
        pos[m.name] = [x, y];
        add('rect', { x, y, width: boxW, height: boxH, rx: 4, fill: '#fff', stroke: '#94a3b8' });
        const t = add('text', { x: x + 5, y: y + 15 }, m.name + ' (' + m.type + ')');
        if ((m.name.length + m.type.length + 3) * 6 > boxW - 10) { t.setAttribute('textLength', boxW - 10); t.setAttribute('lengthAdjust', 'spacingAndGlyphs'); }
      });
    });
    const col = {};
    byPart.forEach((ms, pi) => ms.forEach((m) => { col[m.name] = pi; }));
    for (const e of g.edges) {
      const fa = e.from.split('.')[0], fz = e.to.split('.')[0], a = pos[fa], z = pos[fz];
      if (!a || !z) continue;
      const ya = a[1] + boxH / 2, yz = z[1] + boxH / 2;
      let d;
      if (col[fa] === col[fz]) {
        // Within a part: a bulge on the right side of the column.
        const x = a[0] + boxW, bulge = 14 + 6 * Math.abs(a[1] - z[1]) / (boxH + 14);
        d = `M${x},${ya} C${x + bulge},${ya} ${x + bulge},${yz} ${x},${yz}`;
      } else if (col[fz] > col[fa]) {
        d = `M${a[0] + boxW},${ya} C${a[0] + boxW + 40},${ya} ${z[0] - 40},${yz} ${z[0]},${yz}`;
      } else {
        d = `M${a[0]},${ya} C${a[0] - 40},${ya} ${z[0] + boxW + 40},${yz} ${z[0] + boxW},${yz}`;
      }
      add('path', { d, fill: 'none', stroke: e.cross_part ? '#2563eb' : '#9ca3af', 'stroke-width': 1.2, opacity: 0.8, 'marker-end': 'url(#arrow)' });
    }
    svg.style.maxWidth = W + 'px';
    holder.textContent = ''; holder.appendChild(svg);
  }
  load();
  const timer = setInterval(load, 5000);
  return { kind: 'graph', drawn: () => drawn, push() {}, draw() {}, stop: () => clearInterval(timer) };
}

const MAKERS = { plot, bars, numeric, lamp, log, slider, button, heatmap, graph };

function build() {
  for (const w of gui.widgets) if (w.stop) w.stop();
  grid.textContent = '';
  document.getElementById('title').textContent = layout.page.title || 'mca gui';
  document.getElementById('desc').textContent = layout.page.description || layout.origin;
  document.title = layout.page.title || 'mca gui';
  grid.style.gridTemplateColumns = `repeat(${layout.page.columns}, minmax(0, 1fr))`;
  gui.widgets = layout.widgets.map((w, i) => {
    const b = layout.bound[i] || { signals: [], frame: [], contacts: [] };
    const extras = layout.extras[i] || {};
    const card = el('section', { class: 'card', 'data-kind': w.kind, 'data-index': i, style: `grid-column: span ${Math.min(w.span, layout.page.columns)}` }, grid);
    if (w.kind !== 'button') el('h2', { text: w.title }, card);
    const made = MAKERS[w.kind](w, b, card, extras, i);
    const err = (b.error || '') + (extras.error ? ' ' + extras.error : '');
    if (err.trim()) el('div', { class: 'err', text: err.trim() }, card);
    return made;
  });
  gui.layoutVersion = layout.version;
  gui.layout = layout;
  dirty = true;
}

async function loadLayout() {
  const r = await fetch('/api/layout');
  layout = await r.json();
  build();
}

function setStatus(s) {
  gui.status = s;
  statusEl.className = s.state;
  statusEl.textContent = s.state + (s.message ? ': ' + s.message : '');
}

const events = new EventSource('/api/events');
events.addEventListener('layout', (e) => {
  const v = JSON.parse(e.data).version;
  if (!layout || v !== layout.version) loadLayout();
});
events.addEventListener('status', (e) => setStatus(JSON.parse(e.data)));
events.addEventListener('frame', (e) => {
  if (!layout) return;
  const f = JSON.parse(e.data);
  if (f.v.length !== layout.signals.length) return; // a frame of other bindings, the layout follows
  gui.frames++; gui.last = f;
  for (const w of gui.widgets) w.push(f);
  dirty = true;
});
events.onerror = () => setStatus({ state: 'disconnected', message: 'reconnecting to mca gui' });

// Draw at most once per display frame, only when something arrived.
function loop() {
  if (dirty) { dirty = false; for (const w of gui.widgets) w.draw(); }
  requestAnimationFrame(loop);
}
requestAnimationFrame(loop);
window.addEventListener('resize', () => { dirty = true; });
