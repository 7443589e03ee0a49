// tandem serve: the page. Vanilla JavaScript, no dependencies. Every number shown comes from
// the server's JSON API (the CLI's numbers); this file only draws and reacts.
'use strict';

const $ = (id) => document.getElementById(id);
const NS = 'http://www.w3.org/2000/svg';
const COLORS = ['#1f5fbf', '#d1495b', '#2a9d8f', '#e9a03b', '#6a4c93', '#3d405b', '#8ab17d', '#c05299'];
const METHOD_COLORS = {
  sigma: '#d1495b', lambda: '#2a9d8f', haalman: '#e9a03b', simc: '#6a4c93', amigo: '#3d405b',
  fastest: '#c05299', manual: '#1f5fbf',
};

// Everything the page knows; exposed for the browser tests (read only).
const state = {
  plant: { name: 'seed-right' }, // the request's plant spec
  plantInfo: null, // {name, k, h, T} as the server answered
  region: null, // the /api/region answer
  kp: 0, ki: 0, method: 'manual',
  tune: null, tuneText: '', step: null,
  compare: [],
  busy: false, pending: false, updates: 0, lastUpdateMs: null,
  ident: null, sim: null, errors: [],
};
window.tandem = state;

function setStatus(text, isError) {
  const s = $('status');
  s.textContent = text;
  s.classList.toggle('error', !!isError);
  if (isError) state.errors.push(text);
}

async function api(path, body, contentType) {
  const res = await fetch(path, {
    method: 'POST',
    headers: { 'Content-Type': contentType || 'application/json' },
    body: typeof body === 'string' ? body : JSON.stringify(body),
  });
  const text = await res.text();
  let json = null;
  try { json = JSON.parse(text); } catch (e) { /* reported below */ }
  if (!res.ok) throw new Error((json && json.error) || `${res.status} ${res.statusText}`);
  if (json === null) throw new Error(`${path}: the answer is not JSON`);
  return { json, text };
}

// ---------- numbers ----------
function fmt(v, digits) {
  if (v === null || v === undefined) return '–';
  if (typeof v !== 'number') return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return v.toExponential(3);
  return v.toPrecision(digits || 4);
}

function niceTicks(lo, hi, n) {
  if (!(hi > lo)) { hi = lo + 1; }
  const span = hi - lo;
  const step0 = span / Math.max(1, n);
  const mag = Math.pow(10, Math.floor(Math.log10(step0)));
  const f = step0 / mag;
  const step = (f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10) * mag;
  const ticks = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
    ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return ticks;
}

function extent(arrays, pad) {
  let lo = Infinity, hi = -Infinity;
  for (const a of arrays) for (const v of a) if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
  if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
  if (hi - lo < 1e-12) { const d = Math.abs(lo) * 0.1 || 1; lo -= d; hi += d; }
  const p = (hi - lo) * (pad === undefined ? 0.05 : pad);
  return [lo - p, hi + p];
}

// ---------- SVG plots ----------
function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}

const W = 640, H = 400, M = { l: 72, r: 16, t: 18, b: 50 };

// Draw axes with units, grid, series and points; returns the frame (scales and inverse).
function plot(svg, o) {
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.setAttribute('xmlns', NS);
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const [x0, x1] = o.xr, [y0, y1] = o.yr;
  const pw = W - M.l - M.r, ph = H - M.t - M.b;
  const sx = (x) => M.l + (x - x0) / (x1 - x0) * pw;
  const sy = (y) => M.t + (1 - (y - y0) / (y1 - y0)) * ph;
  const inv = (px, py) => [x0 + (px - M.l) / pw * (x1 - x0), y0 + (1 - (py - M.t) / ph) * (y1 - y0)];
  el('rect', { x: 0, y: 0, width: W, height: H, fill: '#fff' }, svg);
  const grid = el('g', { stroke: '#e6e9ef', 'stroke-width': 1 }, svg);
  const labels = el('g', { 'font-family': 'system-ui, sans-serif', 'font-size': 12, fill: '#333' }, svg);
  for (const t of niceTicks(x0, x1, 7)) {
    el('line', { x1: sx(t), x2: sx(t), y1: M.t, y2: M.t + ph }, grid);
    el('text', { x: sx(t), y: M.t + ph + 16, 'text-anchor': 'middle' }, labels).textContent = fmt(t, 3);
  }
  for (const t of niceTicks(y0, y1, 6)) {
    el('line', { x1: M.l, x2: M.l + pw, y1: sy(t), y2: sy(t) }, grid);
    el('text', { x: M.l - 6, y: sy(t) + 4, 'text-anchor': 'end' }, labels).textContent = fmt(t, 3);
  }
  el('rect', { x: M.l, y: M.t, width: pw, height: ph, fill: 'none', stroke: '#888' }, svg);
  el('text', { x: M.l + pw / 2, y: H - 10, 'text-anchor': 'middle' }, labels).textContent = o.xlabel;
  el('text', { x: 16, y: M.t + ph / 2, 'text-anchor': 'middle', transform: `rotate(-90 16 ${M.t + ph / 2})` }, labels).textContent = o.ylabel;
  const defs = el('defs', {}, svg);
  const clip = el('clipPath', { id: svg.id + '-clip' }, defs);
  el('rect', { x: M.l, y: M.t, width: pw, height: ph }, clip);
  const body = el('g', { 'clip-path': `url(#${svg.id}-clip)` }, svg);
  for (const s of o.series || []) {
    let d = '';
    for (let i = 0; i < s.x.length; i++) {
      if (!Number.isFinite(s.x[i]) || !Number.isFinite(s.y[i])) continue;
      d += (d ? 'L' : 'M') + sx(s.x[i]).toFixed(2) + ' ' + sy(s.y[i]).toFixed(2);
    }
    if (s.closed && d) d += 'Z';
    const p = el('path', {
      d, fill: s.fill || 'none', stroke: s.color || '#333', 'stroke-width': s.width || 1.6,
      'fill-opacity': s.fillOpacity || 0.15,
    }, body);
    if (s.dash) p.setAttribute('stroke-dasharray', s.dash);
    if (s.id) p.setAttribute('id', s.id);
    if (s.curve) p.setAttribute('data-curve', s.curve);
  }
  for (const q of o.points || []) {
    const c = el(q.shape === 'x' ? 'path' : 'circle', {}, body);
    if (q.shape === 'x') {
      const X = sx(q.x), Y = sy(q.y), r = q.r || 5;
      c.setAttribute('d', `M${X - r} ${Y - r}L${X + r} ${Y + r}M${X - r} ${Y + r}L${X + r} ${Y - r}`);
      c.setAttribute('stroke', q.color || '#333');
      c.setAttribute('stroke-width', 2);
    } else {
      c.setAttribute('cx', sx(q.x)); c.setAttribute('cy', sy(q.y)); c.setAttribute('r', q.r || 5);
      c.setAttribute('fill', q.color || '#333');
      c.setAttribute('stroke', '#fff');
    }
    if (q.title) el('title', {}, c).textContent = q.title;
    if (q.label) {
      el('text', { x: sx(q.x) + 8, y: sy(q.y) - 6, 'font-size': 12, 'font-family': 'system-ui, sans-serif', fill: q.color || '#333' }, body).textContent = q.label;
    }
    if (q.attrs) for (const k in q.attrs) c.setAttribute(k, q.attrs[k]);
  }
  const legend = (o.series || []).filter((s) => s.label);
  if (legend.length) {
    const g = el('g', { 'font-family': 'system-ui, sans-serif', 'font-size': 11 }, svg);
    const lx = M.l + pw - 190;
    el('rect', { x: lx - 6, y: M.t + 4, width: 190, height: 16 * legend.length + 6, fill: '#fff', 'fill-opacity': 0.85, stroke: '#ccc' }, g);
    legend.forEach((s, i) => {
      const y = M.t + 16 + 16 * i;
      const l = el('line', { x1: lx, x2: lx + 22, y1: y - 4, y2: y - 4, stroke: s.color, 'stroke-width': 2 }, g);
      if (s.dash) l.setAttribute('stroke-dasharray', s.dash);
      el('text', { x: lx + 28, y, fill: '#222' }, g).textContent = s.label;
    });
  }
  return { sx, sy, inv, body, xr: o.xr, yr: o.yr };
}

function exportSvg(id) {
  const svg = $(id);
  const clone = svg.cloneNode(true);
  clone.setAttribute('xmlns', NS);
  clone.setAttribute('width', W);
  clone.setAttribute('height', H);
  download(`${id.replace('plot-', 'tandem-')}.svg`, new XMLSerializer().serializeToString(clone), 'image/svg+xml');
}

function download(name, text, type) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(new Blob([text], { type }));
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

// ---------- the Kp–Ki plane ----------
let plane = null;

function planeRanges() {
  const r = state.region;
  const l0 = r && r.levels.find((l) => l.region);
  const xs = [], ys = [];
  const whole = $('plane-view').value !== 'designs';
  if (l0 && whole) for (const p of l0.region.polygon) { xs.push(p[0]); ys.push(p[1]); }
  for (const d of (r ? r.designs : [])) { xs.push(d.kp); ys.push(d.ki); }
  xs.push(state.kp); ys.push(state.ki);
  return { xr: extent([xs], whole ? 0.08 : 0.3), yr: extent([ys], whole ? 0.08 : 0.3) };
}

function drawPlane(keepRanges) {
  const r = state.region;
  if (!r) return;
  const rng = keepRanges && plane ? { xr: plane.xr, yr: plane.yr } : planeRanges();
  const series = [];
  r.levels.forEach((l, i) => {
    if (!l.region) return;
    const xs = l.region.polygon.map((p) => p[0]), ys = l.region.polygon.map((p) => p[1]);
    series.push({
      x: xs, y: ys, closed: true, color: i === 0 ? '#1f5fbf' : COLORS[(i + 2) % COLORS.length],
      fill: i === 0 ? '#1f5fbf' : 'none', fillOpacity: 0.08, width: i === 0 ? 2 : 1.3,
      dash: i === 0 ? null : '5 3', label: `σ = ${fmt(l.sigma, 4)} 1/s`, curve: `level-${i}`,
    });
  });
  const points = r.designs.map((d) => ({
    x: d.kp, y: d.ki, r: 6, color: METHOD_COLORS[d.method] || '#333', label: d.method,
    title: `${d.method}: Kp = ${fmt(d.kp)} V/(rad/s), Ki = ${fmt(d.ki)} V/rad`,
    attrs: { class: 'marker', 'data-method': d.method, tabindex: 0, role: 'button', 'aria-label': `Choose the ${d.method} design`, cursor: 'pointer' },
  }));
  points.push({
    x: state.kp, y: state.ki, r: 8, color: '#111',
    title: 'your gains: drag, or focus and use the arrow keys (Shift: larger steps)',
    attrs: { id: 'gain-point', tabindex: 0, role: 'slider', 'aria-label': 'Your gains (Kp, Ki)', 'aria-valuetext': `Kp ${fmt(state.kp)}, Ki ${fmt(state.ki)}`, stroke: '#f0a500', 'stroke-width': 3 },
  });
  const hadFocus = document.activeElement && document.activeElement.id === 'gain-point';
  plane = plot($('plot-plane'), { ...rng, xlabel: 'Kp [V/(rad/s)]', ylabel: 'Ki [V/rad]', series, points });
  if (hadFocus) $('gain-point').focus();
}

function movePoint() {
  const p = $('gain-point');
  if (!p || !plane) return drawPlane(true);
  p.setAttribute('cx', plane.sx(state.kp));
  p.setAttribute('cy', plane.sy(state.ki));
  p.setAttribute('aria-valuetext', `Kp ${fmt(state.kp)}, Ki ${fmt(state.ki)}`);
}

function setGains(kp, ki, method) {
  state.kp = kp; state.ki = ki; state.method = method || 'manual';
  $('kp').value = String(kp);
  $('ki').value = String(ki);
  $('design-name').textContent = state.method;
  movePoint();
  schedule();
}

function svgPoint(evt) {
  const svg = $('plot-plane');
  const pt = svg.createSVGPoint();
  pt.x = evt.clientX; pt.y = evt.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  return plane.inv(p.x, p.y);
}

function initPlane() {
  const svg = $('plot-plane');
  $('plane-view').addEventListener('change', () => drawPlane(false));
  let dragging = false;
  svg.addEventListener('pointerdown', (e) => {
    if (!plane) return;
    const m = e.target.closest && e.target.closest('.marker');
    if (m) { chooseRule(m.getAttribute('data-method')); return; }
    dragging = true;
    svg.setPointerCapture(e.pointerId);
    const [kp, ki] = svgPoint(e);
    setGains(kp, ki);
    e.preventDefault();
  });
  svg.addEventListener('pointermove', (e) => {
    if (!dragging || !plane) return;
    const [kp, ki] = svgPoint(e);
    setGains(kp, ki);
  });
  const stop = () => { dragging = false; };
  svg.addEventListener('pointerup', stop);
  svg.addEventListener('pointercancel', stop);
  svg.addEventListener('keydown', (e) => {
    if (!plane) return;
    const t = e.target;
    if (t.classList && t.classList.contains('marker') && (e.key === 'Enter' || e.key === ' ')) {
      chooseRule(t.getAttribute('data-method'));
      e.preventDefault();
      return;
    }
    if (t.id !== 'gain-point') return;
    const f = e.shiftKey ? 0.1 : 0.01;
    const dx = (plane.xr[1] - plane.xr[0]) * f, dy = (plane.yr[1] - plane.yr[0]) * f;
    const moves = { ArrowRight: [dx, 0], ArrowLeft: [-dx, 0], ArrowUp: [0, dy], ArrowDown: [0, -dy] };
    const m = moves[e.key];
    if (!m) return;
    e.preventDefault();
    setGains(state.kp + m[0], state.ki + m[1]);
  });
}

function chooseRule(method) {
  const d = state.region && state.region.designs.find((x) => x.method === method);
  if (d) setGains(d.kp, d.ki, method);
}

// ---------- live analysis of the chosen design ----------
function designBody() {
  const b = { plant: state.plant, methods: [state.method] };
  if (state.method === 'manual') { b.kp = state.kp; b.ki = state.ki; }
  return b;
}

function schedule() {
  state.pending = true;
  if (!state.busy) runUpdates();
}

async function runUpdates() {
  state.busy = true;
  while (state.pending) {
    state.pending = false;
    const body = designBody();
    const t0 = performance.now();
    try {
      const [tu, st] = await Promise.all([api('/api/tune', body), api('/api/step', body)]);
      state.tune = tu.json; state.tuneText = tu.text; state.step = st.json;
      state.request = body;
      renderDesign();
      state.lastUpdateMs = performance.now() - t0;
      state.updates += 1;
      $('update-time').textContent = `(updated in ${state.lastUpdateMs.toFixed(0)} ms)`;
      setStatus(`${state.plantInfo ? state.plantInfo.name : ''}: ${body.methods[0]} analysed`);
    } catch (err) {
      setStatus(err.message, true);
    }
  }
  state.busy = false;
}

function cell(id, v, digits) {
  const c = $(id);
  c.textContent = fmt(v, digits);
  c.setAttribute('data-value', v === null || v === undefined ? '' : String(v));
}

function renderDesign() {
  const d = state.tune.designs[0];
  cell('m-decay', d.decay_rate);
  $('m-stable').textContent = d.stable ? 'yes' : (d.stability && d.stability.kind) || 'no';
  $('m-stable').setAttribute('data-value', String(d.stable));
  const s = d.step || {}, dist = d.disturbance || {}, mg = d.margins || {};
  cell('m-overshoot', d.step ? s.overshoot_pct : null);
  cell('m-rise', d.step ? s.rise_time_s : null);
  cell('m-settle', d.step ? s.settling_time_s : null);
  cell('m-iae', d.step ? s.iae : null);
  cell('m-dpeak', d.disturbance ? dist.peak_deviation : null);
  cell('m-gm', mg.gain_margin);
  cell('m-pm', mg.phase_margin_deg);
  cell('m-dm', mg.delay_margin_s);
  cell('m-ms', mg.ms);
  drawResponses();
  drawRoots(d);
}

function curves(which) {
  const out = [];
  state.compare.forEach((c, i) => out.push({ x: c.t, y: which === 'step' ? c.y : c.yd, color: COLORS[(i + 1) % COLORS.length], label: c.label, width: 1.3 }));
  const s = state.step && state.step.series[0];
  if (s) out.push({ x: s.t, y: which === 'step' ? s.y : s.yd, color: '#111', width: 2.2, label: `${s.method} (current)`, curve: 'current', id: `curve-${which}` });
  return out;
}

function drawResponses() {
  const st = curves('step');
  const all = st.map((c) => c.x);
  const tr = extent(all.length ? all : [[0, 1]], 0);
  if (st.length) st.push({ x: tr, y: [1, 1], color: '#999', dash: '4 3', width: 1 });
  plot($('plot-step'), { xr: tr, yr: extent(st.map((c) => c.y)), xlabel: 'time t [s]', ylabel: 'wheel speed y [rad/s]', series: st });
  const ds = curves('dist');
  plot($('plot-dist'), { xr: tr, yr: extent(ds.map((c) => c.y)), xlabel: 'time t [s]', ylabel: 'wheel speed y [rad/s] (unit load step)', series: ds });
}

function drawRoots(d) {
  const roots = d.dominant_roots || [];
  const xs = roots.map((r) => r.re).concat([0]), ys = roots.map((r) => r.im).concat([0]);
  const xr = extent([xs], 0.15), yr = extent([ys], 0.15);
  const series = [{ x: [0, 0], y: yr, color: '#b3261e', width: 1, dash: '4 3' }];
  const points = roots.map((r) => ({ x: r.re, y: r.im, shape: 'x', r: 6, color: r.re < 0 ? '#1f5fbf' : '#b3261e', title: `${fmt(r.re)} ${r.im < 0 ? '−' : '+'} ${fmt(Math.abs(r.im))} i (multiplicity ${r.multiplicity})`, attrs: { class: 'root' } }));
  plot($('plot-roots'), { xr, yr, xlabel: 'Re s [1/s]', ylabel: 'Im s [rad/s]', series, points });
}

// ---------- plant ----------
function plantFromInputs() {
  const seed = $('seed').value;
  if (seed) return { name: seed };
  return { k: parseFloat($('plant-k').value), h: parseFloat($('plant-h').value), T: parseFloat($('plant-T').value) };
}

async function loadPlant(spec) {
  setStatus('computing the stability region…');
  try {
    const { json } = await api('/api/region', { plant: spec, methods: ['all', 'fastest'] });
    state.plant = spec;
    state.region = json;
    state.plantInfo = json.plant;
    $('plant-k').value = json.plant.k; $('plant-h').value = json.plant.h; $('plant-T').value = json.plant.T;
    const first = json.designs.find((d) => d.method === 'sigma') || json.designs[0];
    plane = null;
    if (first) { state.kp = first.kp; state.ki = first.ki; state.method = first.method; }
    drawPlane(false);
    setGains(state.kp, state.ki, state.method);
  } catch (err) {
    setStatus(err.message, true);
  }
}

async function identifyFile(file) {
  setStatus(`identifying ${file.name}…`);
  try {
    const text = await file.text();
    const { json } = await api('/api/identify?series=1', text, 'text/csv');
    state.ident = json;
    const p = json.plant;
    $('ident').hidden = false;
    $('ident-text').textContent = `${file.name}: k = ${fmt(p.k)} ${json.units.k}, h = ${fmt(p.h)} ${json.units.h}, T = ${fmt(p.T)} ${json.units.T}; fit ${fmt(json.fit_percent)} % (NRMSE)` + (json.warnings.length ? `; ${json.warnings.join('; ')}` : '');
    const f = json.fit_series;
    plot($('plot-fit'), {
      xr: extent([f.t], 0), yr: extent([f.y, f.model]), xlabel: `time [${json.units.time}]`, ylabel: `output [${json.units.output}]`,
      series: [{ x: f.t, y: f.y, color: '#999', label: 'measured', width: 1 }, { x: f.t, y: f.model, color: '#d1495b', label: 'model', width: 2 }],
    });
    setStatus(`identified ${file.name}`);
  } catch (err) {
    setStatus(err.message, true);
  }
}

function initPlant() {
  $('apply-plant').addEventListener('click', () => loadPlant(plantFromInputs()));
  $('seed').addEventListener('change', () => { if ($('seed').value) loadPlant(plantFromInputs()); });
  for (const id of ['plant-k', 'plant-h', 'plant-T']) {
    $(id).addEventListener('input', () => { $('seed').value = ''; });
    $(id).addEventListener('keydown', (e) => { if (e.key === 'Enter') loadPlant(plantFromInputs()); });
  }
  const drop = $('drop');
  drop.addEventListener('dragover', (e) => { e.preventDefault(); drop.classList.add('over'); });
  drop.addEventListener('dragleave', () => drop.classList.remove('over'));
  drop.addEventListener('drop', (e) => {
    e.preventDefault(); drop.classList.remove('over');
    const f = e.dataTransfer.files[0];
    if (f) identifyFile(f);
  });
  drop.addEventListener('keydown', (e) => { if (e.key === 'Enter' || e.key === ' ') { e.preventDefault(); $('csv-file').click(); } });
  $('csv-file').addEventListener('change', (e) => { const f = e.target.files[0]; if (f) identifyFile(f); });
  $('use-ident').addEventListener('click', () => {
    const p = state.ident.plant;
    $('seed').value = '';
    $('plant-k').value = p.k; $('plant-h').value = p.h; $('plant-T').value = p.T;
    loadPlant({ k: p.k, h: p.h, T: p.T });
  });
  const gainInput = () => {
    const kp = parseFloat($('kp').value), ki = parseFloat($('ki').value);
    if (Number.isFinite(kp) && Number.isFinite(ki)) setGains(kp, ki);
  };
  $('kp').addEventListener('change', gainInput);
  $('ki').addEventListener('change', gainInput);
}

function initCompare() {
  $('keep').addEventListener('click', () => {
    const s = state.step && state.step.series[0];
    const d = state.tune && state.tune.designs[0];
    if (!s || !d) { setStatus('nothing to keep: the current design is unstable', true); return; }
    state.compare.push({ label: `${d.method} Kp ${fmt(d.kp, 3)} Ki ${fmt(d.ki, 3)}`, t: s.t, y: s.y, yd: s.yd });
    renderCompare();
  });
  $('clear-compare').addEventListener('click', () => { state.compare = []; renderCompare(); });
  $('export-json').addEventListener('click', () => {
    if (state.tuneText) download(`tandem-design-${state.method}.json`, state.tuneText, 'application/json');
  });
  for (const b of document.querySelectorAll('.svg-export')) {
    b.addEventListener('click', () => exportSvg(b.getAttribute('data-plot')));
  }
}

function renderCompare() {
  const ul = $('compare-list');
  ul.textContent = '';
  state.compare.forEach((c, i) => {
    const li = document.createElement('li');
    li.style.color = COLORS[(i + 1) % COLORS.length];
    li.textContent = c.label;
    const b = document.createElement('button');
    b.textContent = 'remove';
    b.setAttribute('aria-label', `Remove ${c.label}`);
    b.addEventListener('click', () => { state.compare.splice(i, 1); renderCompare(); });
    li.appendChild(b);
    ul.appendChild(li);
  });
  if (state.step) drawResponses();
}

// ---------- formation ----------
const anim = { frame: null, playing: false, i: 0, marks: null };

async function defaultScenario() {
  const res = await fetch('/api/scenario');
  $('scenario').value = await res.text();
}

async function runSimulation() {
  setStatus('simulating the formation…');
  stopAnimation();
  try {
    const { json } = await api('/api/simulate', $('scenario').value, 'application/toml');
    state.sim = json;
    renderSimulation();
    setStatus(`formation run: ${json.summary.verdict}`);
  } catch (err) {
    setStatus(err.message, true);
  }
}

function renderSimulation() {
  const { summary, timeseries: ts } = state.sim;
  const v = $('verdict');
  v.textContent = `verdict: ${summary.verdict.toUpperCase()} (min body distance ${fmt(summary.min_distance_m)} m${summary.collision ? ', COLLISION' : ''})`;
  v.className = summary.verdict === 'pass' ? 'pass' : 'fail';
  const ul = $('checks');
  ul.textContent = '';
  for (const c of summary.checks || []) {
    const li = document.createElement('li');
    li.className = c.pass ? 'pass' : 'fail';
    li.textContent = `[${c.pass ? 'pass' : 'FAIL'}] ${c.name}: ${fmt(c.value)} (limit ${fmt(c.limit)})`;
    ul.appendChild(li);
  }
  // Paths, equal scales.
  const xs = [], ys = [];
  ts.robots.forEach((r) => { xs.push(r.x, r.x_d); ys.push(r.y, r.y_d); });
  let xr = extent(xs), yr = extent(ys);
  const ar = (W - M.l - M.r) / (H - M.t - M.b);
  const cx = (xr[0] + xr[1]) / 2, cy = (yr[0] + yr[1]) / 2;
  const half = Math.max((xr[1] - xr[0]) / 2, (yr[1] - yr[0]) / 2 * ar);
  xr = [cx - half, cx + half]; yr = [cy - half / ar, cy + half / ar];
  const series = [];
  ts.robots.forEach((r, i) => {
    series.push({ x: r.x, y: r.y, color: COLORS[i % COLORS.length], label: r.name, width: 1.8 });
    if (r.x_d.length) series.push({ x: r.x_d, y: r.y_d, color: COLORS[i % COLORS.length], dash: '4 3', width: 1 });
  });
  const frame = plot($('plot-paths'), { xr, yr, xlabel: 'x [m]', ylabel: 'y [m]', series });
  anim.marks = ts.robots.map((r, i) => el('circle', { r: 6, fill: COLORS[i % COLORS.length], stroke: '#000', class: 'robot-marker' }, frame.body));
  anim.frame = frame;
  const slider = $('time-slider');
  slider.max = String(ts.t.length - 1);
  slider.value = String(ts.t.length - 1);
  showTime(ts.t.length - 1);
  // Errors.
  const units = [...new Set(ts.errors.map((e) => e.unit))];
  plot($('plot-errors'), {
    xr: extent([ts.t], 0), yr: extent(ts.errors.map((e) => e.values)), xlabel: 'time t [s]',
    ylabel: `tracking error [${units.join('] / [')}]`,
    series: ts.errors.map((e, i) => ({ x: ts.t, y: e.values, color: COLORS[i % COLORS.length], label: `${e.name} [${e.unit}]` })),
  });
}

function showTime(i) {
  const ts = state.sim.timeseries;
  anim.i = i;
  ts.robots.forEach((r, k) => {
    anim.marks[k].setAttribute('cx', anim.frame.sx(r.x[i]));
    anim.marks[k].setAttribute('cy', anim.frame.sy(r.y[i]));
  });
  $('time-label').textContent = `${fmt(ts.t[i])} s`;
  $('time-slider').value = String(i);
}

function stopAnimation() { anim.playing = false; $('play').textContent = 'Play'; }

function play() {
  if (!state.sim) return;
  if (anim.playing) { stopAnimation(); return; }
  const n = state.sim.timeseries.t.length;
  if (anim.i >= n - 1) anim.i = 0;
  anim.playing = true;
  $('play').textContent = 'Pause';
  const perFrame = Math.max(1, Math.round(n / 600)); // about 10 s at 60 frames/s
  const tick = () => {
    if (!anim.playing) return;
    showTime(Math.min(n - 1, anim.i + perFrame));
    if (anim.i >= n - 1) { stopAnimation(); return; }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

function initFormation() {
  $('run-sim').addEventListener('click', runSimulation);
  $('reset-scenario').addEventListener('click', defaultScenario);
  $('play').addEventListener('click', play);
  $('time-slider').addEventListener('input', (e) => { if (state.sim) { stopAnimation(); showTime(parseInt(e.target.value, 10)); } });
}

function initTabs() {
  const tabs = [['tab-tuner', 'view-tuner'], ['tab-formation', 'view-formation']];
  const select = (which) => {
    for (const [t, v] of tabs) {
      const on = t === which;
      $(t).setAttribute('aria-selected', String(on));
      $(v).hidden = !on;
    }
    if (which === 'tab-formation' && !$('scenario').value) defaultScenario().catch((e) => setStatus(e.message, true));
  };
  for (const [t] of tabs) $(t).addEventListener('click', () => select(t));
}

window.addEventListener('DOMContentLoaded', () => {
  initTabs();
  initPlane();
  initPlant();
  initCompare();
  initFormation();
  loadPlant(plantFromInputs());
});
