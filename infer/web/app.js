// rdsr-infer serve's page: a drawing canvas, the reconstruction's derived
// pictures and a three.js viewer of the mesh. Every reconstruction goes
// through POST /api/reconstruct (docs/serve.md), the same path as
// rdsr-infer on a file. State for tests is on window.rdsr.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const $ = (id) => document.getElementById(id);
const state = { requests: 0, answered: 0, meshes: 0, lastInfo: null, lastError: null, resultId: null };
window.rdsr = state;

// ---- drawing ---------------------------------------------------------
const sketch = $('sketch');
const ctx = sketch.getContext('2d');
const strokes = [];            // {eraser, width (dataset px), points: [[x, y], ...]}
let tool = 'pen';
let current = null;
let upload = null;             // an uploaded image (Blob) instead of the strokes

function datasetToCanvas(px) { return px * sketch.width / 128; }

function redraw() {
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, sketch.width, sketch.height);
  ctx.lineCap = 'round';
  ctx.lineJoin = 'round';
  for (const s of strokes) {
    ctx.strokeStyle = s.eraser ? '#fff' : '#000';
    ctx.lineWidth = datasetToCanvas(s.eraser ? s.width * 4 : s.width);
    ctx.beginPath();
    s.points.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    if (s.points.length === 1) ctx.lineTo(s.points[0][0] + 0.01, s.points[0][1]);
    ctx.stroke();
  }
}

function point(e) {
  const r = sketch.getBoundingClientRect();
  return [(e.clientX - r.left) * sketch.width / r.width, (e.clientY - r.top) * sketch.height / r.height];
}

sketch.addEventListener('pointerdown', (e) => {
  sketch.setPointerCapture(e.pointerId);
  upload = null;
  current = { eraser: tool === 'eraser', width: parseFloat($('width').value), points: [point(e)] };
  strokes.push(current);
  redraw();
});
sketch.addEventListener('pointermove', (e) => {
  if (!current) return;
  current.points.push(point(e));
  redraw();
});
const endStroke = () => {
  if (!current) return;
  current = null;
  schedule();
};
sketch.addEventListener('pointerup', endStroke);
sketch.addEventListener('pointercancel', endStroke);

function setTool(t) {
  tool = t;
  $('pen').classList.toggle('active', t === 'pen');
  $('eraser').classList.toggle('active', t === 'eraser');
}
$('pen').onclick = () => setTool('pen');
$('eraser').onclick = () => setTool('eraser');
$('undo').onclick = () => { strokes.pop(); upload = null; redraw(); schedule(); };
$('clear').onclick = () => { strokes.length = 0; upload = null; redraw(); cancelPending(); clearMesh(); status(''); };
$('width').oninput = () => { $('width-value').textContent = $('width').value; };
document.addEventListener('keydown', (e) => {
  if (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT') return;
  if ((e.ctrlKey || e.metaKey) && e.key === 'z') { $('undo').onclick(); e.preventDefault(); }
  else if (e.key === 'p') setTool('pen');
  else if (e.key === 'e') setTool('eraser');
});
$('upload').onchange = async (e) => {
  const file = e.target.files[0];
  if (!file) return;
  upload = file;
  strokes.length = 0;
  const img = await createImageBitmap(file).catch(() => null);
  redraw();
  if (img) {
    const k = Math.min(sketch.width / img.width, sketch.height / img.height);
    ctx.drawImage(img, (sketch.width - img.width * k) / 2, (sketch.height - img.height * k) / 2, img.width * k, img.height * k);
  }
  e.target.value = '';
  reconstruct();
};
$('go').onclick = () => reconstruct();
$('method').onchange = () => { $('refine').value = defaultSteps(); schedule(); };
$('refine').onchange = () => schedule();

// ---- requests --------------------------------------------------------
let timer = null;
let pending = null;            // {controller, id}
function schedule() {          // debounced: a burst of strokes makes one request
  clearTimeout(timer);
  timer = setTimeout(reconstruct, 250);
}

function status(text, error = false) {
  $('status').textContent = text;
  $('status').classList.toggle('error', error);
}

async function body() {
  if (upload) return upload;
  if (!strokes.some((s) => !s.eraser)) return null;
  return new Promise((ok) => sketch.toBlob(ok, 'image/png'));
}

// Nothing pending any more: the request is aborted (the server stops its
// refinement), and the mesh of an older drawing is not offered.
function cancelPending() {
  clearTimeout(timer);
  if (pending) pending.controller.abort();
  pending = null;
  state.resultId = null;
  $('dl-obj').disabled = $('dl-ply').disabled = true;
}

async function reconstruct() {
  clearTimeout(timer);
  const blob = await body();
  if (!blob) { cancelPending(); clearMesh(); return; }
  if (pending) pending.controller.abort();      // a newer drawing supersedes it
  const id = 'r' + Date.now().toString(36) + Math.random().toString(36).slice(2, 8);
  const mine = { controller: new AbortController(), id };
  pending = mine;
  const q = new URLSearchParams({ format: 'glb', detail: '1', id });
  if ($('method').value) q.set('method', $('method').value);
  if ($('refine').value !== '') q.set('refine', $('refine').value);
  state.requests++;
  state.lastError = null;
  const t0 = performance.now();
  status('reconstructing...');
  $('refine-progress').value = 0;
  const poll = setInterval(async () => {
    const r = await fetch('/api/progress/' + id).catch(() => null);
    if (!r || !r.ok || pending !== mine) return;
    const p = await r.json();
    if (pending !== mine) return;
    if (p.steps) {
      $('refine-progress').value = p.step / p.steps;
      $('refine-caption').textContent = `refinement: step ${p.step} of ${p.steps}`;
    } else {
      $('refine-caption').textContent = p.state;
    }
  }, 150);
  try {
    const r = await fetch('/api/reconstruct?' + q, { method: 'POST', body: blob, signal: mine.controller.signal,
      headers: { 'Content-Type': blob.type || 'application/octet-stream' } });
    if (pending !== mine) return;
    if (!r.ok) {
      const e = await r.json().catch(() => ({ error: r.statusText }));
      state.lastError = e.error;
      status(`${r.status}: ${e.error}`, true);
      return;
    }
    const info = JSON.parse(r.headers.get('x-rdsr-info'));
    const glb = await r.arrayBuffer();
    // The pictures and losses are in the kept result, not in the header.
    const full = await (await fetch('/api/result/' + info.id, { signal: mine.controller.signal })).json();
    if (pending !== mine) return;
    clearInterval(poll);
    await showMesh(glb);
    if (pending !== mine) return;
    showDetail(full);
    state.lastInfo = info;
    state.resultId = info.id;
    state.answered++;
    const ms = performance.now() - t0;
    status(`${info.method}${info.refine_steps ? `, refined ${info.refine_steps} steps` : ''}: ` +
      `${info.vertices} vertices, ${info.faces} faces in ${ms.toFixed(0)} ms ` +
      `(server ${info.timings_ms.total.toFixed(0)} ms: prepare ${info.timings_ms.prepare.toFixed(0)}, ` +
      `reconstruct ${info.timings_ms.reconstruct.toFixed(0)}, queued ${info.timings_ms.queued.toFixed(0)})`);
    $('dl-obj').disabled = $('dl-ply').disabled = false;
  } catch (e) {
    if (e.name !== 'AbortError') { state.lastError = String(e); status(String(e), true); }
  } finally {
    clearInterval(poll);
    if (pending === mine) pending = null;
  }
}

function showDetail(info) {
  const d = info.detail || {};
  const png = (b64) => (b64 ? 'data:image/png;base64,' + b64 : '');
  $('img-sketch').src = png(d.sketch_png);
  $('img-silhouette').src = png(d.silhouette_png);
  $('img-sr').src = png(d.sr_sketch_png);
  $('sr-caption').textContent = d.sr_sketch_png ? "SR-Net's sketch of the mesh" : (d.sr_sketch_note || '');
  const losses = d.losses || [];
  $('refine-progress').value = losses.length ? 1 : 0;
  $('refine-caption').textContent = losses.length
    ? `refinement: loss ${losses[0].toFixed(3)} to ${losses[losses.length - 1].toFixed(3)} in ${losses.length - 1} steps`
    : 'no refinement';
  const c = $('losses').getContext('2d');
  c.clearRect(0, 0, 160, 90);
  if (losses.length > 1) {
    const lo = Math.min(...losses), hi = Math.max(...losses);
    c.strokeStyle = '#2b3a42';
    c.beginPath();
    losses.forEach((v, i) => {
      const x = 4 + i * 152 / (losses.length - 1), y = 86 - (hi > lo ? (v - lo) / (hi - lo) : 0.5) * 82;
      i ? c.lineTo(x, y) : c.moveTo(x, y);
    });
    c.stroke();
  }
}

// ---- viewer ----------------------------------------------------------
const canvas = $('viewer');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(canvas.width, canvas.height, false);
const CLEAR = 0xeef0f2;
renderer.setClearColor(CLEAR);
const scene = new THREE.Scene();
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(1, 2, 3);
scene.add(sun);
// The front camera of the training data: eye at (0, 0, 3), 50 degrees (DESIGN.md section 6).
const camera = new THREE.PerspectiveCamera(50, 1, 0.05, 50);
const controls = new OrbitControls(camera, canvas);
const material = new THREE.MeshStandardMaterial({ color: 0xc8a070, roughness: 0.7, metalness: 0.0 });
let mesh = null;
const views = { front: [0, 0, 3], side: [3, 0, 0], top: [0, 3, 0.0001] };
function look(name) {
  camera.position.set(...views[name]);
  camera.up.set(0, 1, 0);
  controls.target.set(0, 0, 0);
  controls.update();
}
$('cam-front').onclick = () => look('front');
$('cam-side').onclick = () => look('side');
$('cam-top').onclick = () => look('top');
$('wireframe').onchange = () => { material.wireframe = $('wireframe').checked; };
look('front');

const loader = new GLTFLoader();
function showMesh(glb) {
  return new Promise((ok, fail) => loader.parse(glb, '', (gltf) => {
    clearMesh();
    gltf.scene.traverse((o) => { if (o.isMesh) o.material = material; });
    mesh = gltf.scene;
    scene.add(mesh);
    state.meshes++;
    ok();
  }, fail));
}
function clearMesh() {
  if (mesh) scene.remove(mesh);
  mesh = null;
}
(function frame() {
  requestAnimationFrame(frame);
  controls.update();
  renderer.render(scene, camera);
})();

// The share of the viewer's pixels that are not the background (tests).
state.viewerCoverage = () => {
  renderer.render(scene, camera);
  const gl = renderer.getContext();
  const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const [r, g, b] = [16, 8, 0].map((shift) => (CLEAR >> shift) & 255);   // the sRGB bytes it is drawn with
  let n = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - r) + Math.abs(px[i + 1] - g) + Math.abs(px[i + 2] - b) > 12) n++;
  }
  return n / (w * h);
};

// ---- downloads and server info ---------------------------------------
function download(format) {
  if (state.resultId == null) return;
  const a = document.createElement('a');
  a.href = `/api/result/${state.resultId}/mesh?format=${format}`;
  a.download = `rdsr-${state.resultId}.${format}`;
  a.click();
}
$('dl-obj').onclick = () => download('obj');
$('dl-ply').onclick = () => download('ply');

let served = [];
function defaultSteps() {
  const m = served.find((s) => s.method === $('method').value);
  return m ? m.refine_steps : 0;
}
fetch('/api/info').then((r) => r.json()).then((info) => {
  served = info.methods;
  const select = $('method');
  for (const m of served) {
    const o = document.createElement('option');
    o.value = o.textContent = m.method;
    select.appendChild(o);
  }
  select.value = info.method;
  $('refine').value = defaultSteps();
  $('width').value = $('width-value').textContent = info.input.line_width_px;
  $('server-info').textContent = `rdsr-infer ${info.version}, method ${info.method}` +
    (info.model ? `, model ${info.model}` : ', no model') + `, ${info.limits.workers} workers`;
  state.ready = true;
}).catch((e) => status('cannot reach the server: ' + e, true));
redraw();
