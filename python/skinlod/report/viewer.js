// skinlod report viewer: the original and its levels side by side, playing one clip in sync.
// Everything comes from the page itself (the boot script maps 'three' and its add-ons to blob URLs).
// window.skinlodView is the page's state and controls (used by the browser tests and benchmarks).
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

const data = JSON.parse(document.getElementById('skinlod-data').textContent);
const $ = (id) => document.getElementById(id);
const SVG = 'http://www.w3.org/2000/svg';

const state = {
  clip: 0, time: 0, playing: true, errors: false, wireframe: false, textures: true,
  ready: false, firstFrameMs: null, framesDrawn: 0, loadError: null,
};

// ------------------------------------------------------------------------------------------ payloads

function base64Bytes(text) {
  const raw = atob(text.replace(/\s+/g, ''));
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
  return out;
}

async function payload(id) {
  const element = document.getElementById('blob-' + id);
  const packed = new Blob([base64Bytes(element.textContent)]);
  const stream = packed.stream().pipeThrough(new DecompressionStream('gzip'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

// ------------------------------------------------------------------------------------------ colours

function srgbToLinear(c) { return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4); }

// Error colour ramp (ColorBrewer RdYlBu reversed): blue = no error, red = the legend's top or more.
const RAMP = [[0x31, 0x36, 0x95], [0x45, 0x75, 0xb4], [0x74, 0xad, 0xd1], [0xab, 0xd9, 0xe9], [0xff, 0xff, 0xbf],
  [0xfe, 0xe0, 0x90], [0xfd, 0xae, 0x61], [0xf4, 0x6d, 0x43], [0xd7, 0x30, 0x27]];
const LUT = new Float32Array(256 * 3);
for (let i = 0; i < 256; i++) {
  const x = (i / 255) * (RAMP.length - 1);
  const k = Math.min(RAMP.length - 2, Math.floor(x));
  const u = x - k;
  for (let c = 0; c < 3; c++) {
    const srgb = (RAMP[k][c] * (1 - u) + RAMP[k + 1][c] * u) / 255;
    LUT[3 * i + c] = srgbToLinear(srgb);
  }
}
const RIGID_GREY = srgbToLinear(0.62);

function rampCss(n) {
  return RAMP.map((c, i) => `rgb(${c.join(',')}) ${(100 * i / (RAMP.length - 1)).toFixed(0)}%`).join(', ');
}

// ------------------------------------------------------------------------------------------ scene

const canvas = $('view-canvas');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
renderer.setScissorTest(true);
const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = false;

const models = [];  // per data.models entry: {info, scene, mixer, actions, meshes, label}

function lights(scene) {
  scene.add(new THREE.HemisphereLight(0xffffff, 0x555560, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1, 2, 1.5);
  scene.add(sun);
  scene.add(sun.target);
}

function errorEntry(modelIndex, meshIndex) {
  const entries = (data.errors[String(modelIndex)] || []);
  return entries.find((e) => e.mesh === meshIndex) || null;
}

// A clip the file does not have (test poses): quaternion tracks on the joints' nodes, by uuid.
async function madeClip(gltf, clip, jointNodes) {
  const tracks = [];
  for (const [node, values] of Object.entries(clip.keys.rotations)) {
    if (jointNodes[node] === undefined) continue;
    const object = await gltf.parser.getDependency('node', jointNodes[node]);
    tracks.push(new THREE.QuaternionKeyframeTrack(object.uuid + '.quaternion', clip.keys.times, values));
  }
  return new THREE.AnimationClip(clip.name, clip.end, tracks);
}

async function loadModel(info, index, fallbackClips) {
  const bytes = await payload(info.blob);
  const gltf = await new GLTFLoader().parseAsync(bytes.buffer, '');
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xeef0f3);
  lights(scene);
  scene.add(gltf.scene);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const actions = [];  // one per data.clips entry
  for (const clip of data.clips) {
    // A level written without clips (lod --no-lod-animations) plays the original's: they bind by node name.
    const three = clip.keys ? await madeClip(gltf, clip, info.joint_nodes || {})
      : gltf.animations[clip.index] || fallbackClips[clip.index];
    const action = three ? mixer.clipAction(three) : null;
    if (action) action.play();
    actions.push(action);
  }
  const meshes = [];
  const maps = new Map();  // error entry -> Uint32Array stored vertex -> measured vertex
  for (const entry of (data.errors[String(index)] || [])) {
    const raw = await payload(entry.map_blob);
    maps.set(entry, { map: new Uint32Array(raw.buffer, 0, raw.byteLength / 4), values: await payload(entry.blob) });
  }
  gltf.scene.traverse((object) => {
    if (!object.isMesh) return;
    object.frustumCulled = false;  // skinned bounds follow the bind pose, not the clip
    const where = gltf.parser.associations.get(object) || {};
    const entry = where.meshes === undefined ? null : errorEntry(index, where.meshes);
    const original = object.material;
    // Metals reflect only an environment, and the page has none: an image-based light costs ~30 s of
    // shader work in a software-rendered browser. So metallic glTF materials (metallicFactor defaults
    // to 1) are drawn as dielectrics instead of black.
    if (original.metalness !== undefined && original.metalness > 0) original.metalness = 0;
    const item = { object, original, errorAttr: null, colorAttr: object.geometry.getAttribute('color') };
    item.errorMaterial = new THREE.MeshLambertMaterial({ vertexColors: true });
    if (entry && entry.primitives[String(where.primitives)]) {
      const prim = entry.primitives[String(where.primitives)];
      const count = object.geometry.getAttribute('position').count;
      if (count === prim.count) {
        const { map, values } = maps.get(entry);
        item.slice = map.subarray(prim.offset, prim.offset + prim.count);
        item.values = values;
        item.entry = entry;
        item.errorAttr = new THREE.BufferAttribute(new Float32Array(count * 3), 3);
      } else {
        console.warn(`skinlod: ${info.label} mesh ${where.meshes} primitive ${where.primitives}: ${count} vertices in three.js, ${prim.count} measured; no error colours`);
      }
    }
    if (!item.errorAttr) {  // the original and anything not measured: a neutral grey in error mode
      item.errorMaterial = new THREE.MeshLambertMaterial({ color: new THREE.Color(RIGID_GREY, RIGID_GREY, RIGID_GREY) });
    }
    meshes.push(item);
  });
  return { info, scene, mixer, actions, meshes, gltf };
}

// ------------------------------------------------------------------------------------------ time

function clipInfo() { return data.clips[state.clip] || null; }

function clipDuration() {
  const clip = clipInfo();
  return clip ? Math.max(clip.end, 1e-6) : 1;
}

// Fractional index of `time` in the clip's measured frames: [k, u] with time between frames k and k+1.
function frameAt(time) {
  const clip = clipInfo();
  if (!clip || clip.times.length === 0) return [0, 0];
  const t = clip.times;
  if (time <= t[0] || t.length === 1) return [clip.offset, 0];
  if (time >= t[t.length - 1]) return [clip.offset + t.length - 1, 0];
  let lo = 0, hi = t.length - 1;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] <= time) lo = mid; else hi = mid; }
  return [clip.offset + lo, (time - t[lo]) / (t[hi] - t[lo])];
}

function updateErrorColours() {
  const [k, u] = frameAt(state.time);
  for (const model of models) {
    for (const item of model.meshes) {
      if (!item.errorAttr) continue;
      const n = item.entry.vertices;
      const frames = item.entry.frames;
      const k0 = Math.min(k, frames - 1), k1 = Math.min(k + 1, frames - 1);
      const a = item.values.subarray(k0 * n, (k0 + 1) * n), b = item.values.subarray(k1 * n, (k1 + 1) * n);
      const out = item.errorAttr.array;
      for (let i = 0; i < item.slice.length; i++) {
        const v = item.slice[i];
        const level = Math.round(a[v] * (1 - u) + b[v] * u);
        out[3 * i] = LUT[3 * level]; out[3 * i + 1] = LUT[3 * level + 1]; out[3 * i + 2] = LUT[3 * level + 2];
      }
      item.errorAttr.needsUpdate = true;
    }
  }
}

function applyPose() {
  for (const model of models) {
    model.actions.forEach((action, i) => {
      if (!action) return;
      action.enabled = i === state.clip;
      action.setEffectiveWeight(i === state.clip ? 1 : 0);
      action.time = state.time;
    });
    model.mixer.update(0);
  }
  if (state.errors) updateErrorColours();
}

// ------------------------------------------------------------------------------------------ materials

// Textures off: a neutral clay for every mesh, so the shape reads whatever the file's materials are
// (Male_Adult_08's are black).
const CLAY = new THREE.MeshStandardMaterial({ color: 0xbdbdbd, roughness: 0.85, metalness: 0 });

function applyMaterials() {
  for (const model of models) {
    for (const item of model.meshes) {
      const geometry = item.object.geometry;
      if (state.errors && item.errorAttr) geometry.setAttribute('color', item.errorAttr);
      else if (item.colorAttr) geometry.setAttribute('color', item.colorAttr);
      else geometry.deleteAttribute('color');
      item.object.material = state.errors ? item.errorMaterial : state.textures ? item.original : CLAY;
      item.object.material.wireframe = state.wireframe;
    }
  }
  $('legend').hidden = !state.errors;
  if (state.errors) updateErrorColours();
}

// ------------------------------------------------------------------------------------------ layout

function grid() {
  const n = models.length;
  const cols = n <= 4 ? n : Math.ceil(n / 2);
  return { cols, rows: Math.ceil(n / cols) };
}

function resize() {
  const box = $('viewports');
  const { cols, rows } = grid();
  const width = box.clientWidth, height = Math.max(240, Math.round(width / cols * 1.05) * rows);
  box.style.height = height + 'px';
  renderer.setSize(width, height, false);
  canvas.style.width = width + 'px';
  canvas.style.height = height + 'px';
  camera.aspect = (width / cols) / (height / rows);
  camera.updateProjectionMatrix();
  models.forEach((model, i) => {
    const label = model.label;
    label.style.left = (100 * (i % cols) / cols) + '%';
    label.style.top = (100 * Math.floor(i / cols) / rows) + '%';
    label.style.width = (100 / cols) + '%';
  });
}

function draw() {
  const { cols, rows } = grid();
  const width = canvas.clientWidth, height = canvas.clientHeight;
  const w = width / cols, h = height / rows;
  models.forEach((model, i) => {
    const x = (i % cols) * w, y = height - (Math.floor(i / cols) + 1) * h;  // WebGL's origin is bottom left
    renderer.setViewport(x, y, w, h);
    renderer.setScissor(x, y, w, h);
    renderer.render(model.scene, camera);
  });
}

function frameCamera() {
  const box = new THREE.Box3();
  const original = models[0];
  original.scene.updateMatrixWorld(true);
  original.gltf.scene.traverse((object) => {
    if (!object.isMesh) return;
    if (object.isSkinnedMesh) {
      object.computeBoundingBox();
      box.union(object.boundingBox.clone().applyMatrix4(object.matrixWorld));
    } else {
      object.geometry.computeBoundingBox();
      box.union(object.geometry.boundingBox.clone().applyMatrix4(object.matrixWorld));
    }
  });
  const centre = box.getCenter(new THREE.Vector3());
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  // Far enough for the bounding sphere to fit the narrower of the two fields of view.
  const vertical = THREE.MathUtils.degToRad(camera.fov);
  const horizontal = 2 * Math.atan(Math.tan(vertical / 2) * camera.aspect);
  const distance = 1.08 * (size / 2) / Math.sin(Math.min(vertical, horizontal) / 2);
  camera.near = size / 100;
  camera.far = size * 100;
  camera.position.copy(centre).add(new THREE.Vector3(0.35, 0.2, 1).normalize().multiplyScalar(distance));
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

// ------------------------------------------------------------------------------------------ plots

function svg(tag, attrs, parent) {
  const element = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) element.setAttribute(k, v);
  if (parent) parent.appendChild(element);
  return element;
}

const COLOURS = ['#1b9e77', '#d95f02', '#7570b3', '#e7298a', '#66a61e', '#e6ab02', '#a6761d', '#666666'];

function niceMax(value) {
  if (!(value > 0)) return 1;
  const p = Math.pow(10, Math.floor(Math.log10(value)));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= value) return m * p;
  return 10 * p;
}

function axes(root, x0, y0, w, h, xLabel, yLabel, xTicks, yTicks) {
  svg('rect', { x: x0, y: y0, width: w, height: h, fill: 'none', stroke: '#999' }, root);
  for (const [pos, text] of xTicks) {
    svg('line', { x1: pos, x2: pos, y1: y0 + h, y2: y0 + h + 4, stroke: '#999' }, root);
    svg('text', { x: pos, y: y0 + h + 16, 'text-anchor': 'middle', class: 'tick' }, root).textContent = text;
  }
  for (const [pos, text] of yTicks) {
    svg('line', { x1: x0, x2: x0 + w, y1: pos, y2: pos, stroke: '#e4e4e4' }, root);
    svg('text', { x: x0 - 6, y: pos + 4, 'text-anchor': 'end', class: 'tick' }, root).textContent = text;
  }
  svg('text', { x: x0 + w / 2, y: y0 + h + 34, 'text-anchor': 'middle', class: 'axis' }, root).textContent = xLabel;
  const yl = svg('text', { x: 14, y: y0 + h / 2, 'text-anchor': 'middle', class: 'axis', transform: `rotate(-90 14 ${y0 + h / 2})` }, root);
  yl.textContent = yLabel;
}

function chainPlot() {
  const root = $('plot-chain');
  root.replaceChildren();
  const rows = data.levels.filter((l) => l.heldout_rms !== null && l.triangles > 0);
  if (!rows.length) return;
  const W = 460, H = 260, x0 = 64, y0 = 14, w = W - x0 - 16, h = H - y0 - 46;
  root.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const tris = rows.map((r) => r.triangles);
  const lo = Math.log10(Math.min(...tris)) - 0.1, hi = Math.log10(Math.max(...tris)) + 0.1;
  const ymax = niceMax(Math.max(...rows.map((r) => r.heldout_max)) * 1.05);
  const X = (t) => x0 + w * (Math.log10(t) - lo) / (hi - lo);
  const Y = (e) => y0 + h * (1 - e / ymax);
  const xt = [];
  for (let d = Math.floor(lo); d <= Math.ceil(hi); d++) for (const m of [1, 2, 5]) {
    const v = m * Math.pow(10, d);
    if (Math.log10(v) >= lo && Math.log10(v) <= hi) xt.push([X(v), v >= 1000 ? (v / 1000) + 'k' : String(v)]);
  }
  axes(root, x0, y0, w, h, 'triangles (log scale)', '% of the diagonal', xt, [0, 0.25, 0.5, 0.75, 1].map((f) => [Y(f * ymax), (f * ymax).toPrecision(2)]));
  for (const [key, dash, name] of [['heldout_rms', '', 'held-out RMS'], ['heldout_max', '4 3', 'held-out max']]) {
    const sorted = [...rows].sort((a, b) => a.triangles - b.triangles);
    svg('polyline', { points: sorted.map((r) => `${X(r.triangles)},${Y(r[key])}`).join(' '), fill: 'none', stroke: '#333', 'stroke-dasharray': dash }, root);
    for (const r of sorted) {
      const dot = svg('circle', { cx: X(r.triangles), cy: Y(r[key]), r: 3.5, fill: COLOURS[r.model % COLOURS.length] }, root);
      svg('title', {}, dot).textContent = `${r.label}: ${r.triangles} triangles, ${name} ${r[key].toFixed(4)} %`;
    }
  }
  svg('text', { x: x0 + w - 4, y: y0 + 14, 'text-anchor': 'end', class: 'tick' }, root).textContent = 'solid: RMS, dashed: max';
}

function timePlot() {
  const root = $('plot-time');
  root.replaceChildren();
  const clip = clipInfo();
  const series = clip ? data.series[state.clip] : null;
  if (!clip || !series || clip.plot.length < 2) {
    $('time-caption').textContent = 'No clip to plot (the file has no animation; errors are in the rest pose).';
    return;
  }
  const W = 460, H = 260, x0 = 64, y0 = 14, w = W - x0 - 16, h = H - y0 - 46;
  root.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const times = clip.plot.map((i) => clip.times[i]);
  const t0 = times[0], t1 = times[times.length - 1];
  const ymax = niceMax(Math.max(...series.map((s) => Math.max(...s.rms))) * 1.05);
  const X = (t) => x0 + w * (t - t0) / Math.max(t1 - t0, 1e-9);
  const Y = (e) => y0 + h * (1 - e / ymax);
  axes(root, x0, y0, w, h, `${clip.name}: clip time (s)`, 'RMS, % of the diagonal',
    [0, 0.25, 0.5, 0.75, 1].map((f) => [X(t0 + f * (t1 - t0)), (t0 + f * (t1 - t0)).toFixed(2)]),
    [0, 0.25, 0.5, 0.75, 1].map((f) => [Y(f * ymax), (f * ymax).toPrecision(2)]));
  const hit = svg('rect', { x: x0, y: y0, width: w, height: h, fill: 'transparent', style: 'cursor: crosshair' }, root);
  hit.addEventListener('click', (event) => {
    const box = root.getBoundingClientRect();
    const sx = (event.clientX - box.left) * W / box.width;
    setTime(t0 + (t1 - t0) * Math.min(1, Math.max(0, (sx - x0) / w)));
    setPlaying(false);
  });
  const captions = [];
  for (const s of series) {
    const colour = COLOURS[s.model % COLOURS.length];
    svg('polyline', { points: times.map((t, i) => `${X(t)},${Y(s.rms[i])}`).join(' '), fill: 'none', stroke: colour, 'stroke-width': 1.6, 'pointer-events': 'none' }, root);
    const worst = s.rms.indexOf(Math.max(...s.rms));
    const marker = svg('circle', { cx: X(times[worst]), cy: Y(s.rms[worst]), r: 6, fill: colour, stroke: '#000', class: 'worst', 'data-model': s.model, 'data-time': times[worst] }, root);
    svg('title', {}, marker).textContent = `${data.models[s.model].label}: worst frame at ${times[worst].toFixed(3)} s, RMS ${s.rms[worst].toFixed(4)} % (click to go there)`;
    marker.addEventListener('click', (event) => { event.stopPropagation(); setTime(times[worst]); setPlaying(false); });
    captions.push(`<span style="color:${colour}">●</span> ${data.models[s.model].label}: worst ${s.rms[worst].toFixed(3)} % at ${times[worst].toFixed(2)} s`);
  }
  svg('line', { id: 'time-cursor', x1: X(state.time), x2: X(state.time), y1: y0, y2: y0 + h, stroke: '#c00', 'pointer-events': 'none' }, root);
  root.dataset.t0 = t0; root.dataset.t1 = t1; root.dataset.x0 = x0; root.dataset.w = w;
  $('time-caption').innerHTML = `Two-sided surface RMS in ${times.length} frames of the clip. `
    + 'Circles mark each level\u2019s worst frame: click one, or anywhere in the plot, to jump there. ' + captions.join('; ');
}

function moveTimeCursor() {
  const root = $('plot-time');
  const line = document.getElementById('time-cursor');
  if (!line) return;
  const t0 = +root.dataset.t0, t1 = +root.dataset.t1, x0 = +root.dataset.x0, w = +root.dataset.w;
  const x = x0 + w * Math.min(1, Math.max(0, (state.time - t0) / Math.max(t1 - t0, 1e-9)));
  line.setAttribute('x1', x); line.setAttribute('x2', x);
}

// ------------------------------------------------------------------------------------------ controls

function setClip(index) {
  state.clip = Math.max(0, Math.min(index, Math.max(0, data.clips.length - 1)));
  $('clip').value = String(state.clip);
  $('scrub').max = String(clipDuration());
  setTime(clipInfo() ? clipInfo().start : 0);
  timePlot();
}

function setTime(time) {
  state.time = Math.min(Math.max(time, 0), clipDuration());
  $('scrub').value = String(state.time);
  $('time').textContent = `${state.time.toFixed(2)} / ${clipDuration().toFixed(2)} s`;
  applyPose();
  moveTimeCursor();
}

function setPlaying(on) { state.playing = !!on && data.clips.length > 0; $('play').textContent = state.playing ? 'pause' : 'play'; }
function setErrors(on) { state.errors = !!on; $('errors').checked = state.errors; applyMaterials(); }
function setWireframe(on) { state.wireframe = !!on; $('wireframe').checked = state.wireframe; applyMaterials(); }
function setTextures(on) { state.textures = !!on; $('textures').checked = state.textures; applyMaterials(); }

function buildControls() {
  const select = $('clip');
  data.clips.forEach((clip, i) => {
    const option = document.createElement('option');
    option.value = String(i);
    option.textContent = `${clip.name} (${clip.end.toFixed(2)} s)`;
    select.appendChild(option);
  });
  select.disabled = data.clips.length === 0;
  select.addEventListener('change', () => setClip(+select.value));
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  $('scrub').addEventListener('input', () => { setPlaying(false); setTime(+$('scrub').value); });
  $('errors').addEventListener('change', () => setErrors($('errors').checked));
  $('wireframe').addEventListener('change', () => setWireframe($('wireframe').checked));
  $('textures').addEventListener('change', () => setTextures($('textures').checked));
  $('legend-bar').style.background = `linear-gradient(to right, ${rampCss()})`;
  $('legend-max').textContent = `\u2265 ${data.legend_percent} %`;
  $('legend-mid').textContent = `${(data.legend_percent / 2).toPrecision(2)} %`;
}

// ------------------------------------------------------------------------------------------ main

const clock = new THREE.Clock();

function loop() {
  const dt = Math.min(clock.getDelta(), 0.1);
  if (state.playing) {
    const clip = clipInfo();
    const start = clip ? clip.start : 0;
    let t = state.time + dt;
    if (t > clipDuration()) t = start + ((t - start) % Math.max(clipDuration() - start, 1e-6));
    setTime(t);
  }
  draw();
  state.framesDrawn++;
  if (state.firstFrameMs === null && state.framesDrawn >= 2 && (state.time > 0 || !state.playing)) {
    state.firstFrameMs = performance.now();  // milliseconds since navigation started
    document.body.dataset.firstFrame = String(state.firstFrameMs);
  }
  requestAnimationFrame(loop);
}

async function main() {
  buildControls();
  // The figures and the table need only the page's data: drawn before any model is decoded, so that the
  // first frame shows them whatever a screenshot waits for (no timer, no promise in between).
  setClip(0);
  chainPlot();
  const labels = $('viewports');
  for (let i = 0; i < data.models.length; i++) {
    $('status').textContent = `loading ${data.models[i].label} (${i + 1} of ${data.models.length})\u2026`;
    const model = await loadModel(data.models[i], i, models.length ? models[0].gltf.animations : []);
    const label = document.createElement('div');
    label.className = 'viewport-label';
    const shown = data.models[i].triangles.toLocaleString('en');
    label.textContent = data.models[i].full_triangles
      ? `${data.models[i].label} \u00b7 drawn decimated: ${shown} of ${data.models[i].full_triangles.toLocaleString('en')} triangles`
      : `${data.models[i].label} \u00b7 ${shown} triangles`;
    if (data.models[i].note) label.title = data.models[i].note;
    labels.appendChild(label);
    model.label = label;
    models.push(model);
  }
  $('status').textContent = '';
  resize();
  window.addEventListener('resize', resize);
  setClip(0);
  frameCamera();
  chainPlot();
  applyMaterials();
  setPlaying(true);
  state.ready = true;
  clock.getDelta();
  requestAnimationFrame(loop);
}

window.skinlodView = { state, setClip, setTime, setPlaying, setErrors, setWireframe, setTextures, models };
main().catch((error) => {
  state.loadError = String(error && error.stack || error);
  $('status').textContent = 'The report could not be shown: ' + error;
  console.error(error);
});
