// Spacetime editor: the viewer's page (viewer.js) plus a handle per pose / position goal. Dragging a handle
// sends edits (throttled) to the editing server (viewer/editing.py); the figure follows the streamed iterates.
// window.spacetime gains handles(), motion() and idle() (see docs/editing.md).
await import('/static/viewer.js');
const api = window.spacetime;
const { THREE, scene, camera, canvas, controls, extent, redraw } = api.internals;
const $ = (id) => document.getElementById(id);
const THROTTLE_MS = 50, POLL_MS = 25;

async function getJSON(url) { const r = await fetch(url, { cache: 'no-store' }); return r.json(); }
async function post(url, body) {
  const r = await fetch(url, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
  return { ok: r.ok, body: await r.json() };
}

let handles = await getJSON('/api/edit/handles.json');
let current = await getJSON('/api/edit/motion.json');
let status = await getJSON('/api/edit/status.json');
let frameSeen = status.frame, motionFrame = status.frame, posting = 0, queued = null, lastSent = 0, message = '';
let frameData = null, drag = null, tdrag = null, afterPlace = () => {};

// -- handles: a sphere at each goal's target ----------------------------------------------------------
const COLORS = { position: 0xe67e22, pose: 0x8e44ad };
const group = new THREE.Group();
scene.add(group);
const marks = handles.map((h) => {
  const mesh = new THREE.Mesh(new THREE.SphereGeometry(0.035 * extent, 20, 12),
    new THREE.MeshStandardMaterial({ color: COLORS[h.type] ?? 0xe67e22, transparent: true, opacity: 0.85 }));
  mesh.renderOrder = 3;
  mesh.userData.name = h.name;
  group.add(mesh);
  return { h, mesh };
});

function pointOf(h, data) {
  if (h.type === 'position') {
    const v = [...h.value, 0, 0, 0].slice(0, 3), M = h.matrix;
    return M.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
  }
  const b = data?.bodies?.[h.body];
  return b ? b.position[Math.min(h.i, b.position.length - 1)] : h.point;
}
function placeHandles() {
  for (const k of marks) if (k !== drag?.mark) k.mesh.position.set(...pointOf(k.h, frameData));
  afterPlace();
  redraw();
}
placeHandles();

// the handles' page coordinates (CSS pixels), for tests and scripts
api.handles = () => {
  const r = canvas.getBoundingClientRect();
  return marks.map(({ h, mesh }) => {
    const p = mesh.position.clone().project(camera);
    const tm = mesh.userData.timeMark?.getBoundingClientRect();
    return { name: h.name, type: h.type, t: h.t, value: h.value,
      x: r.left + (p.x * 0.5 + 0.5) * r.width, y: r.top + (-p.y * 0.5 + 0.5) * r.height,
      tx: tm ? tm.left + tm.width / 2 : null, ty: tm ? tm.top + tm.height / 2 : null };
  });
};
api.motion = () => current;

// -- dragging -----------------------------------------------------------------------------------------
const ray = new THREE.Raycaster(), ndc = new THREE.Vector2();
function aim(ev) {
  const r = canvas.getBoundingClientRect();
  ndc.set(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
  ray.setFromCamera(ndc, camera);
}
const stage = $('stage');
stage.addEventListener('pointerdown', (ev) => {
  if (ev.button !== 0) return;
  aim(ev);
  const hit = ray.intersectObjects(marks.map((k) => k.mesh), false)[0];
  if (!hit) return;
  ev.stopPropagation(); ev.preventDefault();              // the orbit controls do not see it
  const mark = marks.find((k) => k.mesh === hit.object);
  const normal = camera.getWorldDirection(new THREE.Vector3());
  drag = { mark, start: mark.mesh.position.clone(), value: [...mark.h.value],
    plane: new THREE.Plane().setFromNormalAndCoplanarPoint(normal, mark.mesh.position) };
  controls.enabled = false;
  stage.setPointerCapture(ev.pointerId);
  schedule(0);
}, true);
stage.addEventListener('pointermove', (ev) => {
  if (!drag) return;
  aim(ev);
  const p = ray.ray.intersectPlane(drag.plane, new THREE.Vector3());
  if (!p) return;
  const { h } = drag.mark;
  let value;
  if (h.type === 'position') {        // in the plane of the view, back to the scene's coordinates (M^T p)
    const M = h.matrix, w = [0, 1, 2].map((j) => M[0][j] * p.x + M[1][j] * p.y + M[2][j] * p.z);
    value = w.slice(0, h.value.length);
    drag.mark.mesh.position.copy(p);
  } else {                            // a pose: its first coordinate follows the horizontal drag
    const dx = p.x - drag.start.x;
    value = [...drag.value];
    value[0] = drag.value[0] + dx;
    drag.mark.mesh.position.set(drag.start.x + dx, drag.start.y, drag.start.z);
  }
  h.value = value;
  if (drag.movedAt === undefined) drag.movedAt = performance.now();
  send({ goal: h.name, value });
  redraw();
}, true);
function endDrag(ev) {
  if (!drag) return;
  send(null, true);
  drag = null;
  controls.enabled = true;
  if (stage.hasPointerCapture(ev.pointerId)) stage.releasePointerCapture(ev.pointerId);
}
stage.addEventListener('pointerup', endDrag, true);
stage.addEventListener('pointercancel', endDrag, true);

// throttled: at most one edit per THROTTLE_MS, the latest one always sent
// Each edit is posted with "wait": the answer comes when it is solved (or superseded) and carries the frame.
let later = null;
function send(edit, flush = false) {
  if (edit) queued = edit;
  if (!queued) return;
  const now = performance.now();
  if (!flush && now - lastSent < THROTTLE_MS) {
    if (!later) later = setTimeout(() => { later = null; send(null); }, THROTTLE_MS - (now - lastSent) + 1);
    return;
  }
  clearTimeout(later); later = null;
  const body = { ...queued, wait: true };
  queued = null; lastSent = now; posting++;
  schedule(POLL_MS);
  post('/api/edit', body).then(({ ok, body: r }) => {
    message = ok ? '' : r.error;
    if (ok && r.status.frame > frameSeen) { status = r.status; showFrame(r.status.frame, r.motion); }
  }).catch((e) => { message = String(e); })
    .finally(() => { posting--; schedule(0); });
}

// -- streamed frames, status, idle ---------------------------------------------------------------------
let waiters = [], polling = false;
const fmt = (x) => (x === null || x === undefined ? '-' : Math.abs(x) < 1e-3 || Math.abs(x) >= 1e4 ? x.toExponential(2) : x.toPrecision(4));
function showStatus() {
  const s = status, m = s.motion;
  const el = $('status');
  const worst = m.worst ? `worst ${m.worst.term} ${fmt(m.worst.value)} at ${m.worst.time.toFixed(3)} s` : 'no violation';
  const head = s.running ? `solving: iteration ${s.iterations}, objective ${fmt(s.objective)}, violation ${fmt(s.violation)}`
    : `${m.status}: ${m.iterations ?? '-'} iterations, objective ${fmt(m.objective)}, ${worst}`;
  const win = s.window ? ` | window ${s.window[0]}-${s.window[1]} s` : '';
  const pre = s.preview ? ` | showing the ${s.preview_samples}-sample preview, solving the full grid` : '';
  el.textContent = `${head}${win}${pre} | edits ${s.edits}, solves ${s.solves}, stopped ${s.stopped}, skipped ${s.skipped}, retried ${s.retries}`
    + (message || s.error ? ` | ${message || s.error}` : '');
  el.className = message || s.error ? 'error' : '';
}
const busy = () => posting > 0 || queued !== null || drag !== null || tdrag !== null || status.running || status.pending
  || status.done < status.accepted;
function showFrame(f, data) {
  frameData = data;
  frameSeen = f;
  api.setMotion(0, frameData);
  api.frames = (api.frames ?? 0) + 1;
  // how long the drag's first move took to show (the edit sent, solved, the frame fetched and set)
  if (drag && drag.movedAt !== undefined && drag.shownMs === undefined) {
    drag.shownMs = performance.now() - drag.movedAt;
    api.firstFrameMs = drag.shownMs;
  }
  placeHandles();
  showStatus();
}
async function poll() {
  if (polling) return;
  polling = true;
  try {
    status = await getJSON('/api/edit/status.json');
    if (status.frame > frameSeen) {
      const f = status.frame, data = await getJSON('/api/motion/0.json');
      if (f > frameSeen) showFrame(f, data);
    }
    if (!busy() && motionFrame < frameSeen) {
      [current, handles] = await Promise.all([getJSON('/api/edit/motion.json'), getJSON('/api/edit/handles.json')]);
      motionFrame = frameSeen;
      for (const k of marks) { k.h = handles.find((h) => h.name === k.h.name) ?? k.h; k.tDrag = undefined; }
      placeHandles();
    }
    showStatus();
    if (!busy() && motionFrame >= frameSeen && status.frame <= frameSeen) {
      const w = waiters; waiters = [];
      w.forEach((r) => r());
    }
  } finally {
    polling = false;
  }
}
// polled every POLL_MS while an edit is in flight (or someone waits for idle), else every 300 ms
let timer = null;
function schedule(ms) { clearTimeout(timer); timer = setTimeout(tick, ms); }
function tick() { poll().catch(() => {}).finally(() => schedule(busy() || waiters.length ? POLL_MS : 300)); }
tick();
// resolves when no solve is running and the page shows the current motion
api.idle = () => new Promise((r) => { waiters.push(r); schedule(0); });

// -- window, save --------------------------------------------------------------------------------------
$('w0').value = '0'; $('w1').value = String(api.duration);
$('windowSet').addEventListener('click', async () => {
  const w = [+$('w0').value, +$('w1').value];
  const r = await post('/api/edit/window', { t0: w[0], t1: w[1] });
  message = r.ok ? '' : r.body.error;
  $('scrub').classList.toggle('windowed', r.ok);
  shade(r.ok ? w : null);
  poll();
});
$('windowClear').addEventListener('click', async () => {
  await post('/api/edit/window', null);
  message = '';
  $('scrub').classList.remove('windowed');
  shade(null);
  poll();
});
// Shift+drag on a plot selects the window on the time axis (then "set" sends it)
const plotEls = [...document.querySelectorAll('.plot')];
const PAD_L = 46, PAD_R = 110;   // the plots' time axis (plots.js)
const timeAt = (el, x) => {
  const r = el.getBoundingClientRect();
  return Math.min(Math.max(((x - r.left - PAD_L) / (r.width - PAD_L - PAD_R)) * api.duration, 0), api.duration);
};
function shade(w) {
  for (const el of plotEls) {
    let band = el.querySelector('.window-band');
    if (!band) { band = document.createElement('div'); band.className = 'window-band'; el.append(band); }
    band.hidden = !w;
    if (!w) continue;
    const width = el.getBoundingClientRect().width - PAD_L - PAD_R;
    band.style.left = `${PAD_L + (w[0] / api.duration) * width}px`;
    band.style.width = `${((w[1] - w[0]) / api.duration) * width}px`;
  }
}
let sel = null;
$('plots').addEventListener('pointerdown', (ev) => {
  const el = ev.target.closest('.plot');
  if (!ev.shiftKey || !el) return;
  ev.stopPropagation(); ev.preventDefault();
  sel = { el, t0: timeAt(el, ev.clientX) };
}, true);
window.addEventListener('pointermove', (ev) => {
  if (!sel) return;
  const t1 = timeAt(sel.el, ev.clientX), w = [Math.min(sel.t0, t1), Math.max(sel.t0, t1)];
  $('w0').value = w[0].toFixed(3); $('w1').value = w[1].toFixed(3);
  shade(w);
});
window.addEventListener('pointerup', () => {
  if (!sel) return;
  sel = null;
  if (+$('w1').value > +$('w0').value) $('windowSet').click();
});
$('save').addEventListener('click', async () => {
  const r = await post('/api/edit/save', {});
  $('saved').textContent = r.ok ? `saved ${r.body.path}` : '';
  message = r.ok ? '' : r.body.error;
  showStatus();
});

// each handle's time: a marker on the first plot's time axis, dragged along it (an "at" edit)
const tmarks = marks.map((k) => {
  const d = document.createElement('div');
  d.className = 'time-handle';
  d.title = `${k.h.name}: drag along the time axis to move the goal in time`;
  d.dataset.goal = k.h.name;
  plotEls[0].append(d);
  k.mesh.userData.timeMark = d;
  d.addEventListener('pointerdown', (ev) => {
    if (ev.button !== 0 || ev.shiftKey) return;
    ev.stopPropagation(); ev.preventDefault();
    tdrag = k;
    d.setPointerCapture(ev.pointerId);
    schedule(0);
  });
  d.addEventListener('pointermove', (ev) => {
    if (tdrag !== k) return;
    const t = Math.round(timeAt(plotEls[0], ev.clientX) * 1e4) / 1e4;
    k.tDrag = t;
    afterPlace();
    send({ goal: k.h.name, at: t });
  });
  const end = () => { if (tdrag !== k) return; tdrag = null; if (k.tDrag !== undefined) k.h.t = k.tDrag; send(null, true); };
  d.addEventListener('pointerup', end);
  d.addEventListener('pointercancel', end);
  return d;
});
afterPlace = () => {
  const width = plotEls[0].getBoundingClientRect().width - PAD_L - PAD_R;
  marks.forEach((k, j) => { tmarks[j].style.left = `${PAD_L + ((k.tDrag ?? k.h.t) / api.duration) * width}px`; });
};
new ResizeObserver(() => afterPlace()).observe(plotEls[0]);
afterPlace();
showStatus();
api.editing = true;
