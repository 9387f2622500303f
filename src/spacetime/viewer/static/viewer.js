// Spacetime viewer: the character(s), floor, gravity, targets and forces in three.js; a timeline and plots.
// Data come from /api/motion/N.json (see viewer/data.py): y-up, metres, seconds, quaternions x y z w.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { Plot } from '/static/plots.js';

const api = { ready: false, time: 0, duration: 0, motions: [] };
window.spacetime = api;
const $ = (id) => document.getElementById(id);

const list = await (await fetch('/api/motions.json')).json();
const motions = await Promise.all(list.map((m) => fetch(`/api/motion/${m.id}.json`).then((r) => r.json())));
api.motions = motions.map((m) => m.label);
const T = Math.max(...motions.map((m) => m.duration));
api.duration = T;
$('title').textContent = motions.map((m) => `${m.label} (${m.status})`).join('  vs  ');
if (motions.length > 1) $('layout').value = 'side';

// -- three.js scene ----------------------------------------------------------------------------------
const canvas = $('view');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f5f7);
scene.add(new THREE.HemisphereLight(0xffffff, 0x6b7785, 1.1));
const sun = new THREE.DirectionalLight(0xffffff, 1.7);
sun.position.set(3, 5, 2);
scene.add(sun);

// bounds of everything that moves
const box = new THREE.Box3();
for (const m of motions) {
  for (const b of Object.values(m.bodies)) for (const p of b.position) box.expandByPoint(new THREE.Vector3(...p));
  for (const tg of m.targets) box.expandByPoint(new THREE.Vector3(...tg.p));
}
const extent = Math.max(...motions.map((m) => m.extent), box.getSize(new THREE.Vector3()).length() * 0.6, 0.2);
const centre = box.getCenter(new THREE.Vector3());

// floor: the model's plane (drawn from its geom) plus a grid; particles get a faint reference grid
const floorY = motions.find((m) => m.floor !== null)?.floor ?? null;
const gridY = floorY ?? box.min.y - 0.08 * extent;
const grid = new THREE.GridHelper(extent * 6, 30, floorY === null ? 0xd5d9de : 0x9aa5b1,
  floorY === null ? 0xe4e7eb : 0xc3cad2);
grid.position.set(centre.x, gridY + 1e-4 * extent, centre.z);
if (floorY === null && motions[0].planar) {
  // a planar motion with no floor (a 2D particle): graph paper behind the plane of motion instead
  grid.rotation.x = Math.PI / 2;
  grid.position.set(centre.x, centre.y, box.min.z - 0.05 * extent);
}
scene.add(grid);

// the world body's own geoms (an MJCF floor plane, fixed obstacles), shared by all motions
for (const m of motions.slice(0, 1)) for (const mesh of m.static) scene.add(meshFrom(mesh));

// gravity's direction, up and to the side of the action
const g0 = new THREE.Vector3(...motions[0].gravity);
let gravityArrow = null;
if (g0.length() > 1e-9) {
  const at = new THREE.Vector3(box.min.x - 0.15 * extent, box.max.y + 0.1 * extent, centre.z);
  gravityArrow = new THREE.ArrowHelper(g0.clone().normalize(), at, 0.3 * extent, 0x34495e, 0.08 * extent, 0.05 * extent);
  scene.add(gravityArrow);
}

function meshFrom(m, opts = {}) {
  const geo = new THREE.BufferGeometry();
  geo.setAttribute('position', new THREE.Float32BufferAttribute(m.positions, 3));
  geo.setAttribute('normal', new THREE.Float32BufferAttribute(m.normals, 3));
  geo.setIndex(m.indices);
  const opacity = (opts.opacity ?? 1) * m.rgba[3];
  const mat = new THREE.MeshStandardMaterial({
    color: new THREE.Color(m.rgba[0], m.rgba[1], m.rgba[2]), roughness: 0.75, metalness: 0.0,
    transparent: opacity < 1, opacity, depthWrite: opacity >= 1, side: m.kind === 'plane' ? THREE.DoubleSide : THREE.FrontSide,
  });
  if (opts.tint) mat.color.lerp(new THREE.Color(opts.tint), 0.45);
  return new THREE.Mesh(geo, mat);
}

function character(m, opts) {
  const g = new THREE.Group();
  const bodies = {};
  for (const [name, b] of Object.entries(m.bodies)) {
    const node = new THREE.Group();
    node.name = name;
    for (const mesh of b.meshes) node.add(meshFrom(mesh, opts));
    if (!b.meshes.length) {
      node.add(new THREE.Mesh(new THREE.SphereGeometry(0.02 * extent, 12, 8),
        new THREE.MeshStandardMaterial({ color: 0x888888, transparent: (opts.opacity ?? 1) < 1, opacity: opts.opacity ?? 1 })));
    }
    g.add(node);
    bodies[name] = node;
  }
  return { group: g, bodies };
}

// where in the sample table time t falls: index i and weight w between samples i and i+1
function locate(times, t) {
  const n = times.length;
  if (t <= times[0]) return [0, 0];
  if (t >= times[n - 1]) return [n - 2, 1];
  let lo = 0, hi = n - 1;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (times[mid] <= t) lo = mid; else hi = mid; }
  return [lo, (t - times[lo]) / (times[lo + 1] - times[lo])];
}
const qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
function pose(m, bodies, t) {
  const [i, w] = locate(m.times, t);
  for (const [name, node] of Object.entries(bodies)) {
    const b = m.bodies[name];
    const p = b.position[i], p1 = b.position[i + 1];
    node.position.set(p[0] + w * (p1[0] - p[0]), p[1] + w * (p1[1] - p[1]), p[2] + w * (p1[2] - p[2]));
    qa.fromArray(b.quaternion[i]); qb.fromArray(b.quaternion[i + 1]);
    node.quaternion.slerpQuaternions(qa, qb, w);
  }
}
function rowAt(times, rows, t) {      // linear in time, skipping null rows (forces of the end samples)
  const [i, w] = locate(times, t);
  let a = rows[i], b = rows[i + 1];
  if (!a || a[0] === null) a = b;
  if (!b || b[0] === null) b = a;
  if (!a || a[0] === null) return null;
  return a.map((v, k) => v + w * (b[k] - v));
}

const TINTS = [null, '#7f8fa6'];
const views = motions.map((m, k) => {
  const v = { m, root: new THREE.Group(), ghosts: new THREE.Group(), arrows: [], targets: [] };
  v.char = character(m, { tint: TINTS[k] });
  v.root.add(v.char.group, v.ghosts);
  // the path of the first body (the root): a thin line through all samples
  const first = Object.values(m.bodies)[0];
  if (first) {
    const path = new THREE.BufferGeometry().setFromPoints(first.position.map((p) => new THREE.Vector3(...p)));
    v.path = new THREE.Line(path, new THREE.LineBasicMaterial({ color: k ? 0x7f8fa6 : 0x8a94a6, transparent: true, opacity: 0.7 }));
    v.root.add(v.path);
  }
  // constraint targets
  for (const tg of m.targets) {
    const colour = { point: 0xc0392b, contact: 0x16a085 }[tg.kind] ?? 0x6c7a89;
    const mat = new THREE.MeshStandardMaterial({ color: colour, transparent: true });
    const geo = tg.kind === 'point' ? new THREE.BoxGeometry(1, 1, 1).scale(0.035 * extent, 0.035 * extent, 0.035 * extent)
      : tg.kind === 'contact' ? new THREE.SphereGeometry(0.018 * extent, 16, 8)
        : new THREE.SphereGeometry(tg.r, 32, 16);
    const mesh = new THREE.Mesh(geo, mat);
    mesh.position.set(...tg.p);
    mesh.renderOrder = 2;
    v.root.add(mesh);
    v.targets.push({ tg, mesh });
  }
  buildArrows(v);
  scene.add(v.root);
  return v;
});

// force arrows: contacts (green) and forces on a particle (orange)
function buildArrows(v) {
  const m = v.m;
  for (const a of v.arrows) v.root.remove(a.helper);
  v.arrows = [];
  const maxNorm = (rows) => Math.max(1e-12, ...rows.filter((r) => r && r[0] !== null).map((r) => Math.hypot(...r)));
  for (const [name, c] of Object.entries(m.contacts)) {
    v.arrows.push({ name, rows: c.force, at: (t) => rowAt(m.times, c.point, t), max: maxNorm(c.force), color: 0x16a085 });
  }
  for (const [name, f] of Object.entries(m.body_forces)) {
    v.arrows.push({ name, rows: f.force, at: () => v.char.bodies[f.body].position.toArray(), max: maxNorm(f.force), color: 0xe67e22 });
  }
  const cmax = Math.max(1e-12, ...v.arrows.filter((a) => a.color === 0x16a085).map((a) => a.max));
  for (const a of v.arrows) {
    if (a.color === 0x16a085) a.max = cmax;   // one scale for all contacts, so they compare
    a.helper = new THREE.ArrowHelper(new THREE.Vector3(0, 1, 0), new THREE.Vector3(), 1, a.color);
    v.root.add(a.helper);
  }
}

function buildGhosts() {
  const on = $('ghosts').checked, n = Math.max(2, Math.min(40, +$('ghostCount').value || 8));
  for (const v of views) {
    v.ghosts.clear();
    if (!on) continue;
    for (let k = 0; k < n; k++) {
      const t = (k / (n - 1)) * v.m.duration;
      const c = character(v.m, { opacity: 0.22, tint: TINTS[views.indexOf(v)] });
      pose(v.m, c.bodies, t);
      v.ghosts.add(c.group);
    }
  }
}

// -- camera -------------------------------------------------------------------------------------------
const camera = new THREE.PerspectiveCamera(35, 1, extent * 0.01, extent * 100);
const dir = !motions[0].planar ? new THREE.Vector3(-0.55, 0.45, 0.85)
  : new THREE.Vector3(0, floorY === null ? 0 : 0.18, 1);   // planar: from the side (a little above a floor)
// far enough that the bounding sphere of the motion (plus a body's reach) fits the view
const radius = Math.max(0.5 * box.getSize(new THREE.Vector3()).length(), 0.25 * extent) + 0.1 * extent;
camera.position.copy(centre).addScaledVector(dir.normalize(), 1.15 * radius / Math.tan(THREE.MathUtils.degToRad(17.5)));
const controls = new OrbitControls(camera, canvas);
controls.target.copy(centre);
controls.update();
controls.addEventListener('change', () => { dirty = true; });

// -- labels -------------------------------------------------------------------------------------------
const tags = [];
function tag(text, cls = 'tag') {
  const el = document.createElement('div');
  el.className = cls; el.textContent = text;
  $('labels').append(el);
  tags.push(el);
  return el;
}
const gTag = gravityArrow ? tag('g') : null;
const sideTags = motions.map((m, k) => tag(`${'AB'[k] ?? k}: ${m.label}`, 'tag side'));

// -- time ---------------------------------------------------------------------------------------------
let t = 0, playing = false, dirty = true, last = performance.now();
function setTime(x) {
  t = Math.min(Math.max(x, 0), T);
  api.time = t;
  $('scrub').value = String(Math.round((t / T) * 1000));
  $('clock').textContent = `${t.toFixed(3)} s`;
  for (const p of plots) p.cursor(t);
  dirty = true;
}
api.setTime = (x) => { setTime(x); frame(); };

function update() {
  const showTargets = $('targets').checked, showForces = $('forces').checked;
  for (const v of views) {
    const tm = Math.min(t, v.m.duration);
    pose(v.m, v.char.bodies, tm);
    const eps = Math.max(0.02 * v.m.duration, 1e-6);
    for (const { tg, mesh } of v.targets) {
      const active = tm >= tg.t0 - (tg.t0 === tg.t1 ? eps : 1e-9) && tm <= tg.t1 + (tg.t0 === tg.t1 ? eps : 1e-9);
      mesh.visible = showTargets;
      if (tg.kind === 'contact') {       // the contact point, shown while the contact holds
        const p = rowAt(v.m.times, v.m.contacts[tg.track].point, tm);
        mesh.visible = showTargets && active && !!p;
        if (p) mesh.position.set(...p);
        mesh.material.opacity = 0.9;
        continue;
      }
      mesh.material.opacity = tg.kind === 'point' ? (active ? 1.0 : 0.2) : (active ? 0.4 : 0.1);
      mesh.material.depthWrite = tg.kind === 'point' && active;
    }
    for (const a of v.arrows) {
      const f = rowAt(v.m.times, a.rows, tm), p = a.at(tm);
      const n = f ? Math.hypot(...f) : 0;
      a.helper.visible = showForces && !!p && n > 1e-6 * a.max;
      if (!a.helper.visible) continue;
      const len = 0.3 * extent * n / a.max;
      a.helper.position.set(...p);
      a.helper.setDirection(new THREE.Vector3(...f).normalize());
      a.helper.setLength(len, Math.min(0.3 * len, 0.06 * extent), Math.min(0.2 * len, 0.04 * extent));
    }
  }
}

function place(el, v, w, h, x0) {
  const p = v.clone().project(camera);
  el.style.left = `${x0 + (p.x * 0.5 + 0.5) * w}px`;
  el.style.top = `${(-p.y * 0.5 + 0.5) * h}px`;
}

function frame() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * renderer.getPixelRatio()) || canvas.height !== Math.round(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
  }
  update();
  const side = $('layout').value === 'side' && views.length > 1;
  renderer.setScissorTest(side);
  if (side) {
    const wi = Math.floor(w / views.length);
    views.forEach((v, k) => {
      views.forEach((o) => { o.root.visible = o === v; });
      camera.aspect = wi / h; camera.updateProjectionMatrix();
      renderer.setViewport(k * wi, 0, wi, h); renderer.setScissor(k * wi, 0, wi, h);
      renderer.render(scene, camera);
      sideTags[k].style.left = `${k * wi + 8}px`; sideTags[k].hidden = false;
    });
    if (gTag) place(gTag, gravityArrow.position, wi, h, 0);
  } else {
    views.forEach((o) => { o.root.visible = true; });
    camera.aspect = w / h; camera.updateProjectionMatrix();
    renderer.setViewport(0, 0, w, h);
    renderer.render(scene, camera);
    sideTags.forEach((el, k) => { el.hidden = views.length < 2; el.style.left = `${8 + 220 * k}px`; });
    if (gTag) place(gTag, gravityArrow.position, w, h, 0);
  }
  dirty = false;
}

function loop(now) {
  const dt = (now - last) / 1000;
  last = now;
  if (playing) {
    let next = t + dt * +$('speed').value;
    if (next >= T) {
      if ($('loop').checked) next = next % T;
      else { next = T; playing = false; $('play').innerHTML = '&#9654;'; }
    }
    setTime(next);
  }
  if (dirty) frame();
  requestAnimationFrame(loop);
}

// -- controls ------------------------------------------------------------------------------------------
$('scrub').addEventListener('input', (ev) => { setTime((+ev.target.value / 1000) * T); });
$('play').addEventListener('click', () => {
  playing = !playing;
  if (playing && t >= T) setTime(0);
  $('play').innerHTML = playing ? '&#10073;&#10073;' : '&#9654;';
});
window.addEventListener('keydown', (ev) => { if (ev.code === 'Space' && ev.target.tagName !== 'INPUT') { ev.preventDefault(); $('play').click(); } });
for (const id of ['layout', 'targets', 'forces']) $(id).addEventListener('change', () => { dirty = true; });
for (const id of ['ghosts', 'ghostCount']) $(id).addEventListener('change', () => { buildGhosts(); dirty = true; });
$('reportToggle').addEventListener('change', (ev) => { $('report').hidden = !ev.target.checked; dirty = true; });
new ResizeObserver(() => { dirty = true; }).observe($('stage'));

// the solver report(s)
for (const m of motions) {
  const pre = document.createElement('pre');
  pre.textContent = m.report;
  $('report').append(pre);
}

// -- plots ---------------------------------------------------------------------------------------------
function column(rows, j) { return rows.map((r) => (r ? r[j] : null)); }
function seriesOf(motions) {
const dofSeries = [], actSeries = [];
motions.forEach((m, k) => {
  const pre = motions.length > 1 ? `${'AB'[k] ?? k}:` : '';
  m.dofs.forEach((d, j) => dofSeries.push({ label: pre + d, t: m.times, y: column(m.q, j), dash: k > 0, color: j }));
  let c = 0;
  for (const [name, rows] of Object.entries(m.actuation)) {
    const comps = rows.find((r) => r && r[0] !== null)?.length ?? 0;
    for (let j = 0; j < comps; j++) {
      actSeries.push({ label: pre + (comps > 1 ? `${name}[${j}]` : name), t: m.times, y: column(rows, j), dash: k > 0, color: c++ });
    }
  }
  if (!c && m.generalized_forces) {
    m.generalized_forces[1]?.forEach((_, j) => actSeries.push({ label: `${pre}tau ${m.dofs[j] ?? j}`, t: m.times,
      y: column(m.generalized_forces, j), dash: k > 0, color: j }));
  }
});
return [dofSeries, actSeries];
}
const [dofSeries, actSeries] = seriesOf(motions);
const plots = [
  new Plot($('plots'), 'degrees of freedom', dofSeries, motions[0].phases, T, (x) => setTime(x)),
  new Plot($('plots'), 'actuation', actSeries, motions[0].phases, T, (x) => setTime(x)),
];
api.cursorX = (i) => +plots[i].el.dataset.cursorX;

// for tests and for people poking at the page: simple pixel statistics of the 3D view
api.pixelStats = () => {
  frame();
  const c = document.createElement('canvas');
  c.width = 160; c.height = 100;
  const g = c.getContext('2d');
  g.drawImage(canvas, 0, 0, c.width, c.height);
  const d = g.getImageData(0, 0, c.width, c.height).data;
  const colours = new Set();
  let ink = 0;
  const sig = [];
  for (let i = 0; i < d.length; i += 4) {
    colours.add((d[i] >> 3) << 10 | (d[i + 1] >> 3) << 5 | (d[i + 2] >> 3));
    if (Math.abs(d[i] - 244) + Math.abs(d[i + 1] - 245) + Math.abs(d[i + 2] - 247) > 30) ink++;
    sig.push(d[i] + d[i + 1] + d[i + 2]);
  }
  return { colours: colours.size, ink: ink / (c.width * c.height), sig };
};

// a new motion for view k (the editing page streams them): same character, new samples
function setMotion(k, m) {
  const v = views[k];
  v.m = m;
  motions[k] = m;
  const first = Object.values(m.bodies)[0];
  if (v.path && first) {
    v.path.geometry.dispose();
    v.path.geometry = new THREE.BufferGeometry().setFromPoints(first.position.map((p) => new THREE.Vector3(...p)));
  }
  v.targets.forEach((o, j) => { const tg = m.targets[j]; if (tg) { o.tg = tg; o.mesh.position.set(...tg.p); } });
  buildArrows(v);
  buildGhosts();
  seriesOf(motions).forEach((series, j) => plots[j].setSeries(series));
  $('title').textContent = motions.map((x) => `${x.label} (${x.status})`).join('  vs  ');
  dirty = true;
}
api.setMotion = setMotion;
// for pages built on this one (the editing page, edit.js)
api.internals = { THREE, scene, camera, canvas, controls, views, extent, redraw: () => { dirty = true; } };

buildGhosts();
setTime(0);
frame();
requestAnimationFrame(loop);
api.ready = true;
