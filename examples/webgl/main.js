// aogpu WebGL2 sample: one baked AO volume (raw + JSON sidecar) and its mesh (OBJ), drawn on
// a ground plane with shaders/lib/ao_volume.glsl, the same file the Python side tests.
'use strict';

const params = new URLSearchParams(location.search);
const SHADER_ROOT = new URL(params.get('shaders') || '../../shaders/', location.href);
// Test hook: the headless-browser test waits on this, and reads what was drawn.
const state = window.aogpu = { ready: false, error: null, info: {}, frames: 0 };

const statusEl = document.getElementById('status');
function fail(err) {
  const message = err && err.message ? err.message : String(err);
  state.error = message;
  statusEl.textContent = message;
  statusEl.className = 'error';
  console.error('aogpu sample:', message);
}
window.addEventListener('error', (e) => fail(e.error || e.message));
window.addEventListener('unhandledrejection', (e) => fail(e.reason));

async function fetchOk(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`cannot load ${url}: HTTP ${r.status}`);
  return r;
}

// #include "path" resolved against shaders/, each file once (as aogpu/gl/shaders.py does).
async function loadShader(name, seen = new Set()) {
  const text = await (await fetchOk(new URL(name, SHADER_ROOT))).text();
  const out = [];
  for (const line of text.split('\n')) {
    const m = line.match(/^\s*#\s*include\s+["<]([^">]+)[">]/);
    if (!m) { out.push(line); continue; }
    if (seen.has(m[1])) continue;
    seen.add(m[1]);
    out.push(await loadShader(m[1], seen));
  }
  return out.join('\n');
}

// --- column-major 4x4 matrices ---------------------------------------------------------
const M = {
  identity: () => new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
  mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++)
      for (let r = 0; r < 4; r++) {
        let s = 0;
        for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
        o[c * 4 + r] = s;
      }
    return o;
  },
  fromRows(rows) {  // rows[r][c]
    const o = new Float32Array(16);
    for (let r = 0; r < 4; r++) for (let c = 0; c < 4; c++) o[c * 4 + r] = rows[r][c];
    return o;
  },
  invert(m) {  // general inverse by cofactors
    const inv = new Float32Array(16);
    const [a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33] = m;
    const b00 = a00 * a11 - a01 * a10, b01 = a00 * a12 - a02 * a10, b02 = a00 * a13 - a03 * a10;
    const b03 = a01 * a12 - a02 * a11, b04 = a01 * a13 - a03 * a11, b05 = a02 * a13 - a03 * a12;
    const b06 = a20 * a31 - a21 * a30, b07 = a20 * a32 - a22 * a30, b08 = a20 * a33 - a23 * a30;
    const b09 = a21 * a32 - a22 * a31, b10 = a21 * a33 - a23 * a31, b11 = a22 * a33 - a23 * a32;
    const det = b00 * b11 - b01 * b10 + b02 * b09 + b03 * b08 - b04 * b07 + b05 * b06;
    if (!det) throw new Error('singular object transform');
    const d = 1 / det;
    inv[0] = (a11 * b11 - a12 * b10 + a13 * b09) * d; inv[1] = (a02 * b10 - a01 * b11 - a03 * b09) * d;
    inv[2] = (a31 * b05 - a32 * b04 + a33 * b03) * d; inv[3] = (a22 * b04 - a21 * b05 - a23 * b03) * d;
    inv[4] = (a12 * b08 - a10 * b11 - a13 * b07) * d; inv[5] = (a00 * b11 - a02 * b08 + a03 * b07) * d;
    inv[6] = (a32 * b02 - a30 * b05 - a33 * b01) * d; inv[7] = (a20 * b05 - a22 * b02 + a23 * b01) * d;
    inv[8] = (a10 * b10 - a11 * b08 + a13 * b06) * d; inv[9] = (a01 * b08 - a00 * b10 - a03 * b06) * d;
    inv[10] = (a30 * b04 - a31 * b02 + a33 * b00) * d; inv[11] = (a21 * b02 - a20 * b04 - a23 * b00) * d;
    inv[12] = (a11 * b07 - a10 * b09 - a12 * b06) * d; inv[13] = (a00 * b09 - a01 * b07 + a02 * b06) * d;
    inv[14] = (a31 * b01 - a30 * b03 - a32 * b00) * d; inv[15] = (a20 * b03 - a21 * b01 + a22 * b00) * d;
    return inv;
  },
  transpose3(m) {  // transpose of the upper-left 3x3, as a column-major mat3
    return new Float32Array([m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]]);
  },
  apply(m, p) {
    return [0, 1, 2].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]);
  },
  perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return M.fromRows([[f / aspect, 0, 0, 0], [0, f, 0, 0], [0, 0, (far + near) * nf, 2 * far * near * nf], [0, 0, -1, 0]]);
  },
  lookAt(eye, target, up) {
    const sub = (a, b) => a.map((v, i) => v - b[i]);
    const norm = (a) => { const l = Math.hypot(...a); return a.map((v) => v / l); };
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const f = norm(sub(target, eye)), s = norm(cross(f, up)), u = cross(s, f);
    return M.fromRows([[...s, -dot(s, eye)], [...u, -dot(u, eye)], [...f.map((v) => -v), dot(f, eye)], [0, 0, 0, 1]]);
  },
};

// The matrix a shader needs: world -> the volume's [0,1]^3 texture coordinates.
// worldToVolume = (translate(-lo), then scale 1/(hi - lo)) * inverse(objectToWorld).
function worldToVolume(objectToWorld, bounds) {
  const [lo, hi] = bounds;
  const s = [0, 1, 2].map((i) => 1 / (hi[i] - lo[i]));
  const boxToUvw = M.fromRows([[s[0], 0, 0, -lo[0] * s[0]], [0, s[1], 0, -lo[1] * s[1]],
                               [0, 0, s[2], -lo[2] * s[2]], [0, 0, 0, 1]]);
  return M.mul(boxToUvw, M.invert(objectToWorld));
}

// --- inputs ------------------------------------------------------------------------------
function parseOBJ(text) {
  const pos = [], tris = [];
  for (const raw of text.split('\n')) {
    const t = raw.trim().split(/\s+/);
    if (t[0] === 'v') pos.push(+t[1], +t[2], +t[3]);
    else if (t[0] === 'f') {
      const n = pos.length / 3;
      const idx = t.slice(1).map((s) => { const i = parseInt(s, 10); return i < 0 ? n + i : i - 1; });
      for (let k = 1; k + 1 < idx.length; k++) tris.push(idx[0], idx[k], idx[k + 1]);
    }
  }
  const positions = new Float32Array(pos), indices = new Uint32Array(tris);
  if (!indices.length) throw new Error('the OBJ has no faces');
  for (const i of indices) if (!(i >= 0 && i < positions.length / 3)) throw new Error('OBJ face index out of range');
  const normals = new Float32Array(positions.length);  // area-weighted vertex normals
  for (let t = 0; t < indices.length; t += 3) {
    const [a, b, c] = [indices[t], indices[t + 1], indices[t + 2]].map((i) => i * 3);
    const e1 = [0, 1, 2].map((k) => positions[b + k] - positions[a + k]);
    const e2 = [0, 1, 2].map((k) => positions[c + k] - positions[a + k]);
    const n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    for (const v of [a, b, c]) for (let k = 0; k < 3; k++) normals[v + k] += n[k];
  }
  return { positions, normals, indices };
}

async function loadVolume(gl, url) {
  const meta = await (await fetchOk(url)).json();
  if (meta.format !== 'aogpu-volume' || meta.version !== 1)
    throw new Error(`${url} is not an aogpu volume sidecar of version 1`);
  const enc = meta.encoding.name;
  const [nx, ny, nz] = meta.resolution;
  const bytes = await (await fetchOk(new URL(meta.data_file, new URL(url, location.href)))).arrayBuffer();
  if (bytes.byteLength !== meta.byte_length) throw new Error(`${meta.data_file}: ${bytes.byteLength} bytes, sidecar says ${meta.byte_length}`);
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_3D, tex);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  // Texel (i, j, k) = cell (x, y, z); the raw file is x fastest, then y, then z: upload as is.
  if (enc === 'rgba16f')
    gl.texImage3D(gl.TEXTURE_3D, 0, gl.RGBA16F, nx, ny, nz, 0, gl.RGBA, gl.HALF_FLOAT, new Uint16Array(bytes));
  else if (enc === 'rgba8')   // plain UNORM, never SRGB8_ALPHA8: the data are not colours
    gl.texImage3D(gl.TEXTURE_3D, 0, gl.RGBA8, nx, ny, nz, 0, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(bytes));
  else if (enc === 'rgba32f' && gl.getExtension('OES_texture_float_linear'))
    gl.texImage3D(gl.TEXTURE_3D, 0, gl.RGBA32F, nx, ny, nz, 0, gl.RGBA, gl.FLOAT, new Float32Array(bytes));
  else throw new Error(`volume encoding ${enc} cannot be filtered here: export with --encoding rgba16f`);
  gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);  // no mipmaps
  gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  for (const wrap of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T, gl.TEXTURE_WRAP_R])
    gl.texParameteri(gl.TEXTURE_3D, wrap, gl.CLAMP_TO_EDGE);
  return { tex, meta, rgba8: enc === 'rgba8' };
}

function compile(gl, vertSrc, fragSrc) {
  const stage = (type, src, name) => {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`${name} failed to compile: ${gl.getShaderInfoLog(s)}`);
    return s;
  };
  const p = gl.createProgram();
  gl.attachShader(p, stage(gl.VERTEX_SHADER, vertSrc, 'webgl/scene.vert'));
  gl.attachShader(p, stage(gl.FRAGMENT_SHADER, fragSrc, 'webgl/scene.frag'));
  gl.bindAttribLocation(p, 0, 'a_position');
  gl.bindAttribLocation(p, 1, 'a_normal');
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`link failed: ${gl.getProgramInfoLog(p)}`);
  return p;
}

function makeMesh(gl, positions, normals, indices) {
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  for (const [loc, data] of [[0, positions], [1, normals]]) {
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  }
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
  gl.bindVertexArray(null);
  return { vao, count: indices.length };
}

// --- main --------------------------------------------------------------------------------
async function main() {
  const canvas = document.getElementById('canvas');
  const width = +(params.get('w') || 960), height = +(params.get('h') || 600);
  canvas.width = width; canvas.height = height;
  canvas.style.width = `${width}px`; canvas.style.height = `${height}px`;
  const viewSel = document.getElementById('view'), aoBox = document.getElementById('ao');
  viewSel.value = params.get('view') || 'scene';
  aoBox.checked = params.get('ao') !== '0';
  // No antialiasing in the top-down AO view: one fragment per pixel centre, for the pixel test.
  const gl = canvas.getContext('webgl2', { antialias: viewSel.value !== 'top-ao', preserveDrawingBuffer: true });
  if (!gl) throw new Error('this browser has no WebGL2');
  const debugInfo = gl.getExtension('WEBGL_debug_renderer_info');
  state.info.renderer = debugInfo ? gl.getParameter(debugInfo.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);

  const volumeUrl = params.get('volume'), meshUrl = params.get('mesh');
  if (!volumeUrl || !meshUrl) throw new Error('give ?volume=NAME.json&mesh=NAME.obj (see the README)');
  const [vert, frag, objText, volume] = await Promise.all([
    loadShader('webgl/scene.vert'), loadShader('webgl/scene.frag'),
    fetchOk(meshUrl).then((r) => r.text()), loadVolume(gl, volumeUrl)]);
  const program = compile(gl, vert, frag);
  const obj = parseOBJ(objText);

  // The model's object -> world transform: a z-up mesh is turned to this sample's y-up world.
  const objectToWorld = params.get('up') === 'z'
    ? M.fromRows([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]]) : M.identity();
  const toVolume = worldToVolume(objectToWorld, volume.meta.bounds);
  const normalToVolume = M.transpose3(objectToWorld);

  // World-space boxes of the mesh and of the volume.
  const box = (pts) => [0, 1, 2].map((k) => [Math.min(...pts.map((p) => p[k])), Math.max(...pts.map((p) => p[k]))]);
  let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < obj.positions.length; i += 3) {
    const w = M.apply(objectToWorld, [obj.positions[i], obj.positions[i + 1], obj.positions[i + 2]]);
    lo = lo.map((v, k) => Math.min(v, w[k])); hi = hi.map((v, k) => Math.max(v, w[k]));
  }
  const [blo, bhi] = volume.meta.bounds;
  const corners = [];
  for (let c = 0; c < 8; c++) corners.push(M.apply(objectToWorld, [c & 1 ? bhi[0] : blo[0], c & 2 ? bhi[1] : blo[1], c & 4 ? bhi[2] : blo[2]]));
  const vbox = box(corners);

  // Ground: a large quad in world space at the model's lowest point.
  const groundY = lo[1];
  const centre = [0, 1, 2].map((k) => 0.5 * (lo[k] + hi[k]));
  const radius = 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  const g = 4 * radius;
  const ground = makeMesh(gl,
    new Float32Array([centre[0] - g, groundY, centre[2] - g, centre[0] + g, groundY, centre[2] - g,
                      centre[0] + g, groundY, centre[2] + g, centre[0] - g, groundY, centre[2] + g]),
    new Float32Array([0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0]), new Uint32Array([0, 2, 1, 0, 3, 2]));
  const model = makeMesh(gl, obj.positions, obj.normals, obj.indices);
  Object.assign(state.info, { groundY, volumeFootprint: { x: vbox[0], z: vbox[2] }, triangles: obj.indices.length / 3,
                              resolution: volume.meta.resolution, encoding: volume.meta.encoding.name });

  let az = +(params.get('az') || 35) * Math.PI / 180, el = +(params.get('el') || 22) * Math.PI / 180;
  const u = (name) => gl.getUniformLocation(program, name);

  function draw() {
    const top = viewSel.value === 'top-ao';
    let viewProj;
    if (top) {  // orthographic, looking down -y: screen right = +x, screen up = -z
      const [x0, x1] = vbox[0], [z0, z1] = vbox[2];
      viewProj = M.fromRows([[2 / (x1 - x0), 0, 0, -(x1 + x0) / (x1 - x0)],
                             [0, 0, -2 / (z1 - z0), (z1 + z0) / (z1 - z0)], [0, 0, 0, 0], [0, 0, 0, 1]]);
    } else {
      const d = 2.7 * radius;
      const eye = [centre[0] + d * Math.cos(el) * Math.sin(az), centre[1] + d * Math.sin(el), centre[2] + d * Math.cos(el) * Math.cos(az)];
      viewProj = M.mul(M.perspective(35 * Math.PI / 180, width / height, 0.05 * radius, 20 * radius), M.lookAt(eye, centre, [0, 1, 0]));
    }
    gl.viewport(0, 0, width, height);
    gl.clearColor(0.11, 0.12, 0.13, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(program);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_3D, volume.tex);
    gl.uniform1i(u('u_volume'), 0);
    gl.uniform1i(u('u_rgba8'), volume.rgba8 ? 1 : 0);
    gl.uniformMatrix4fv(u('u_worldToVolume'), false, toVolume);
    gl.uniformMatrix3fv(u('u_worldToVolumeNormal'), false, normalToVolume);
    gl.uniform1i(u('u_aoEnabled'), aoBox.checked ? 1 : 0);
    gl.uniform1i(u('u_mode'), top ? 1 : 0);
    gl.uniformMatrix4fv(u('u_viewProj'), false, viewProj);
    const sun = [0.45, 0.8, 0.35], sl = Math.hypot(...sun);
    gl.uniform3fv(u('u_sunDir'), sun.map((v) => v / sl));
    if (top) gl.disable(gl.DEPTH_TEST);  // the ground alone: its AO term, nothing in front of it
    gl.uniformMatrix4fv(u('u_model'), false, M.identity());
    gl.uniform3fv(u('u_albedo'), [0.50, 0.48, 0.45]);
    gl.bindVertexArray(ground.vao);
    gl.drawElements(gl.TRIANGLES, ground.count, gl.UNSIGNED_INT, 0);
    if (!top) {
      gl.uniformMatrix4fv(u('u_model'), false, objectToWorld);
      gl.uniform3fv(u('u_albedo'), [0.55, 0.72, 0.45]);
      gl.bindVertexArray(model.vao);
      gl.drawElements(gl.TRIANGLES, model.count, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
    const err = gl.getError();
    if (err !== gl.NO_ERROR) throw new Error(`WebGL error 0x${err.toString(16)}`);
    state.frames += 1;
  }

  aoBox.addEventListener('change', draw);
  viewSel.addEventListener('change', draw);
  let dragging = null;
  canvas.addEventListener('pointerdown', (e) => { dragging = [e.clientX, e.clientY]; });
  window.addEventListener('pointerup', () => { dragging = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!dragging) return;
    az -= (e.clientX - dragging[0]) * 0.01;
    el = Math.max(-0.1, Math.min(1.5, el + (e.clientY - dragging[1]) * 0.01));
    dragging = [e.clientX, e.clientY];
    draw();
  });
  draw();
  const [nx, ny, nz] = volume.meta.resolution;
  statusEl.textContent = `${obj.indices.length / 3} triangles · volume ${nx}×${ny}×${nz} ${volume.meta.encoding.name}`;
  statusEl.title = state.info.renderer;
  state.ready = true;
}

main().catch(fail);
