"""The assembly as glTF 2.0 (``assembly.glb``) and a self-contained HTML page that plays it.

The GLB holds every part once per distinct solid (meshes shared between
parts of one size), one node per part named by its id, coloured by kind as
in the STEP, and an animation of one crank turn sampled from the kinematic
model (translation and rotation per part, looping). Any glTF viewer (Blender,
three.js, online viewers) opens it. ``viewer.html`` embeds the same bytes
and a small WebGL2 player written here (no library, nothing downloaded):
drag to orbit, wheel to zoom, a slider for the crank angle. Units: glTF
wants metres and Y up; a root node scales the millimetres and turns the
body's Z up into Y up.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from cadgen_base.errors import CadgenError

_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _UINT = 5126, 5125


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices ``(n, 3, 3)``, signs kept continuous."""
    n = rot.shape[0]
    q = np.empty((n, 4))
    for k in range(n):
        m = rot[k]
        tr = np.trace(m)
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            q[k] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
        else:
            i = int(np.argmax(np.diag(m)))
            j, kk = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[kk, kk])
            v = np.empty(4)
            v[i] = 0.25 * s
            v[j] = (m[j, i] + m[i, j]) / s
            v[kk] = (m[kk, i] + m[i, kk]) / s
            v[3] = (m[kk, j] - m[j, kk]) / s
            q[k] = v
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for k in range(1, n):  # the shorter way round between samples, for interpolation
        if q[k] @ q[k - 1] < 0:
            q[k] = -q[k]
    return q


def glb_bytes(name: str, instances: list, manifolds: list, frames: np.ndarray, seconds_per_turn: float = 4.0,
              pose: int = 0) -> bytes:
    """The GLB file.

    Args:
        name: The automaton's name (root node).
        instances: :class:`cadgen.cad.Instance` objects (placements at several crank angles).
        manifolds: Their meshes in their own frames (:func:`cadgen.collide.part_manifolds`).
        frames: Indices into the instances' placements for one crank turn, in order (the loop closes
            back to the first).
        seconds_per_turn: Length of the animation.
        pose: Index of the placement the nodes rest at (the STEP's crank angle).

    Raises:
        CadgenError: A placement is not a rigid motion (it cannot be written as rotation and translation).
    """
    from cadgen.cad import COLORS
    from cadgen.render import _rgb

    blob = bytearray()
    views: list[dict[str, Any]] = []
    accessors: list[dict[str, Any]] = []

    def add(data: np.ndarray, target: int | None = None) -> int:
        while len(blob) % 4:
            blob.append(0)
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": data.nbytes}
        if target is not None:
            view["target"] = target
        blob.extend(data.tobytes())
        views.append(view)
        return len(views) - 1

    def accessor(data: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        comp = _UINT if data.dtype == np.uint32 else _FLOAT
        acc: dict[str, Any] = {"bufferView": add(data, target), "componentType": comp,
                               "count": int(data.shape[0]), "type": kind}
        if bounds:
            flat = data.reshape(data.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        accessors.append(acc)
        return len(accessors) - 1

    materials: list[dict[str, Any]] = []
    mat_index: dict[str, int] = {}
    meshes: list[dict[str, Any]] = []
    mesh_index: dict[tuple[int, str], int] = {}
    nodes: list[dict[str, Any]] = [{"name": name, "rotation": [-0.7071067811865476, 0.0, 0.0, 0.7071067811865476],
                                    "scale": [0.001, 0.001, 0.001], "children": []}]
    frames = np.asarray(frames, dtype=int)
    n_frames = frames.size
    times = np.linspace(0.0, seconds_per_turn, n_frames + 1).astype(np.float32)
    time_acc = accessor(times, "SCALAR", bounds=True) if n_frames > 1 else None
    channels: list[dict[str, Any]] = []
    samplers: list[dict[str, Any]] = []
    for inst, man in zip(instances, manifolds):
        kind = inst.kind
        if kind not in mat_index:
            r, g, b = (float(v) for v in _rgb(COLORS.get(kind, "gray")))
            mat_index[kind] = len(materials)
            materials.append({"name": kind, "pbrMetallicRoughness": {
                "baseColorFactor": [r, g, b, 1.0], "metallicFactor": 0.1, "roughnessFactor": 0.7}})
        key = (id(man), kind)
        if key not in mesh_index:
            mesh = man.to_mesh()
            pos = np.ascontiguousarray(np.asarray(mesh.vert_properties, dtype=np.float32)[:, :3])
            idx = np.ascontiguousarray(np.asarray(mesh.tri_verts, dtype=np.uint32).reshape(-1))
            prim = {"attributes": {"POSITION": accessor(pos, "VEC3", _ARRAY_BUFFER, bounds=True)},
                    "indices": accessor(idx, "SCALAR", _ELEMENT_ARRAY_BUFFER), "material": mat_index[kind]}
            mesh_index[key] = len(meshes)
            meshes.append({"name": inst.id, "primitives": [prim]})
        m = np.asarray(inst.matrices, dtype=float)
        dets = np.linalg.det(m[:, :3, :3])
        if np.any(np.abs(dets - 1.0) > 1e-6):
            raise CadgenError(f"{inst.id}: its placement is not a rotation (det {dets.min():.3f}); "
                              "cannot write it to glTF")
        q0 = _quaternions(m[[pose], :3, :3])[0]
        node = {"name": inst.id, "mesh": mesh_index[key], "translation": [float(v) for v in m[pose, :3, 3]],
                "rotation": [float(v) for v in q0]}
        nodes[0]["children"].append(len(nodes))
        if time_acc is not None:
            sel = np.append(frames, frames[0])
            t = m[sel, :3, 3].astype(np.float32)
            q = _quaternions(m[sel, :3, :3]).astype(np.float32)
            for path, data, kind_ in (("translation", t, "VEC3"), ("rotation", q, "VEC4")):
                if np.ptp(data, axis=0).max() < 1e-7:
                    continue  # this part does not move that way
                samplers.append({"input": time_acc, "output": accessor(np.ascontiguousarray(data), kind_),
                                 "interpolation": "LINEAR"})
                channels.append({"sampler": len(samplers) - 1, "target": {"node": len(nodes), "path": path}})
        nodes.append(node)
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "cadgen"},
        "scene": 0, "scenes": [{"name": name, "nodes": [0]}], "nodes": nodes, "meshes": meshes,
        "materials": materials, "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    if channels:
        doc["animations"] = [{"name": "one crank turn", "channels": channels, "samplers": samplers}]
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    while len(blob) % 4:
        blob.append(0)
    total = 12 + 8 + len(js) + 8 + len(blob)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(js), b"JSON") + js
            + struct.pack("<I4s", len(blob), b"BIN\x00") + bytes(blob))


def read_glb(data: bytes) -> tuple[dict[str, Any], bytes]:
    """The JSON document and binary chunk of a GLB (checks the container)."""
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2 or total != len(data):
        raise CadgenError("not a glTF 2.0 binary file")
    jlen, jtype = struct.unpack_from("<I4s", data, 12)
    if jtype != b"JSON":
        raise CadgenError("GLB: first chunk is not JSON")
    doc = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack_from("<I4s", data, 20 + jlen)
    if btype != b"BIN\x00":
        raise CadgenError("GLB: second chunk is not BIN")
    return doc, data[28 + jlen:28 + jlen + blen]


def write_viewer(glb: bytes, path: Path, title: str) -> Path:
    """A self-contained HTML page (the GLB inlined as base64) that plays the assembly's crank turn."""
    import html

    page = _PAGE.replace("__TITLE__", html.escape(title)).replace(
        "__GLB__", base64.b64encode(glb).decode("ascii"))
    path = Path(path)
    path.write_text(page, encoding="utf-8")
    return path


_PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{margin:0;font:14px sans-serif;background:#fff;color:#222;overflow:hidden}
canvas{display:block;width:100vw;height:100vh}
#bar{position:fixed;left:10px;top:8px;background:rgba(255,255,255,.85);padding:4px 8px;border-radius:4px}
#bar input{vertical-align:middle;width:220px}
</style></head><body>
<canvas id="view"></canvas>
<div id="bar"><b>__TITLE__</b> &nbsp; <button id="play">pause</button>
crank <input id="crank" type="range" min="0" max="359" value="0"> <span id="deg">0</span>&deg;
&nbsp; <span id="status" data-state="loading">loading</span>
<br><small>drag to turn the view, wheel to zoom</small></div>
<script id="glb" type="application/octet-stream">__GLB__</script>
<script>
"use strict";
const status = document.getElementById("status");
function fail(msg) { status.textContent = msg; status.dataset.state = "error"; throw new Error(msg); }
const bin = Uint8Array.from(atob(document.getElementById("glb").textContent.trim()), c => c.charCodeAt(0));
const dv = new DataView(bin.buffer);
if (dv.getUint32(0, true) !== 0x46546C67) fail("not a GLB");
const jlen = dv.getUint32(12, true);
const doc = JSON.parse(new TextDecoder().decode(bin.subarray(20, 20 + jlen)));
const body = 28 + jlen;
function data(ai) {
  const a = doc.accessors[ai], v = doc.bufferViews[a.bufferView];
  const n = a.count * {SCALAR: 1, VEC3: 3, VEC4: 4}[a.type];
  const off = body + (v.byteOffset || 0);
  return a.componentType === 5125 ? new Uint32Array(bin.buffer.slice(off, off + 4 * n))
                                   : new Float32Array(bin.buffer.slice(off, off + 4 * n));
}
const canvas = document.getElementById("view");
const gl = canvas.getContext("webgl2", {antialias: true});
if (!gl) fail("this browser has no WebGL2");
function shader(type, src) {
  const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) fail(gl.getShaderInfoLog(s));
  return s;
}
const prog = gl.createProgram();
gl.attachShader(prog, shader(gl.VERTEX_SHADER, `#version 300 es
in vec3 pos; uniform mat4 model, viewproj; out vec3 world;
void main() { vec4 w = model * vec4(pos, 1.0); world = w.xyz; gl_Position = viewproj * w; }`));
gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, `#version 300 es
precision highp float; in vec3 world; uniform vec3 color, eye; out vec4 frag;
void main() {
  vec3 n = normalize(cross(dFdx(world), dFdy(world)));   // flat shading, no normals needed
  vec3 l = normalize(eye - world);
  frag = vec4(color * (0.38 + 0.62 * abs(dot(n, l))), 1.0);
}`));
gl.linkProgram(prog);
if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) fail(gl.getProgramInfoLog(prog));
gl.useProgram(prog);
const loc = {pos: gl.getAttribLocation(prog, "pos"), model: gl.getUniformLocation(prog, "model"),
             viewproj: gl.getUniformLocation(prog, "viewproj"), color: gl.getUniformLocation(prog, "color"),
             eye: gl.getUniformLocation(prog, "eye")};
const meshes = doc.meshes.map(m => {
  const p = m.primitives[0], vao = gl.createVertexArray(); gl.bindVertexArray(vao);
  const vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, vb);
  gl.bufferData(gl.ARRAY_BUFFER, data(p.attributes.POSITION), gl.STATIC_DRAW);
  gl.enableVertexAttribArray(loc.pos); gl.vertexAttribPointer(loc.pos, 3, gl.FLOAT, false, 0, 0);
  const ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
  const idx = data(p.indices); gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
  const c = doc.materials[p.material].pbrMetallicRoughness.baseColorFactor;
  return {vao, count: idx.length, color: c.slice(0, 3), min: doc.accessors[p.attributes.POSITION].min,
          max: doc.accessors[p.attributes.POSITION].max};
});
// --- small matrix helpers (column-major, as WebGL wants) ---
function mul(a, b) { const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) { let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k]; o[c * 4 + r] = s; } return o; }
function trs(t, q, s) { const [x, y, z, w] = q, o = new Float32Array(16);
  o[0] = (1 - 2 * (y * y + z * z)) * s; o[1] = 2 * (x * y + z * w) * s; o[2] = 2 * (x * z - y * w) * s;
  o[4] = 2 * (x * y - z * w) * s; o[5] = (1 - 2 * (x * x + z * z)) * s; o[6] = 2 * (y * z + x * w) * s;
  o[8] = 2 * (x * z + y * w) * s; o[9] = 2 * (y * z - x * w) * s; o[10] = (1 - 2 * (x * x + y * y)) * s;
  o[12] = t[0]; o[13] = t[1]; o[14] = t[2]; o[15] = 1; return o; }
function apply(m, p) { return [0, 1, 2].map(r => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]); }
const root = doc.nodes[0], rootM = trs([0, 0, 0], root.rotation, root.scale[0]);
const parts = root.children.map(i => ({node: doc.nodes[i], index: i, t: doc.nodes[i].translation,
                                      r: doc.nodes[i].rotation}));
const anim = (doc.animations || [])[0];
let period = 0;
if (anim) for (const ch of anim.channels) {
  const s = anim.samplers[ch.sampler], part = parts.find(p => p.index === ch.target.node);
  const times = data(s.input); period = times[times.length - 1];
  part[ch.target.path === "translation" ? "tk" : "rk"] = {times, values: data(s.output)};
}
function sample(track, time, width, rest) {
  if (!track) return rest;
  const ts = track.times, n = ts.length; let k = 0;
  while (k < n - 2 && ts[k + 1] <= time) k++;
  const f = Math.min(1, Math.max(0, (time - ts[k]) / (ts[k + 1] - ts[k])));
  const out = []; for (let i = 0; i < width; i++)
    out.push(track.values[k * width + i] * (1 - f) + track.values[(k + 1) * width + i] * f);
  if (width === 4) { const l = Math.hypot(...out); return out.map(v => v / l); }
  return out;
}
// The scene's bounds at rest, for the camera.
let lo = [1e9, 1e9, 1e9], hi = [-1e9, -1e9, -1e9];
for (const p of parts) { const m = mul(rootM, trs(p.t, p.r, 1)), me = meshes[p.node.mesh];
  for (const c of [[me.min[0], me.min[1], me.min[2]], [me.max[0], me.max[1], me.max[2]]]) {
    const w = apply(m, c); for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], w[i]); hi[i] = Math.max(hi[i], w[i]); } } }
const center = lo.map((v, i) => (v + hi[i]) / 2), radius = Math.hypot(...hi.map((v, i) => v - lo[i])) / 2;
let az = 0.9, el = 0.35, dist = 2.1 * radius, playing = true, crankDeg = 0, last = performance.now();
const hash = new URLSearchParams(location.hash.slice(1));
if (hash.has("angle")) { crankDeg = Number(hash.get("angle")) % 360; playing = false; }
const slider = document.getElementById("crank"), deg = document.getElementById("deg");
const play = document.getElementById("play");
play.onclick = () => { playing = !playing; play.textContent = playing ? "pause" : "play"; };
play.textContent = playing ? "pause" : "play";
slider.oninput = () => { crankDeg = Number(slider.value); playing = false; play.textContent = "play"; };
let drag = null;
canvas.onmousedown = e => drag = [e.clientX, e.clientY];
window.onmouseup = () => drag = null;
window.onmousemove = e => { if (!drag) return; az -= (e.clientX - drag[0]) * 0.01;
  el = Math.max(-1.5, Math.min(1.5, el + (e.clientY - drag[1]) * 0.01)); drag = [e.clientX, e.clientY]; };
canvas.onwheel = e => { e.preventDefault(); dist *= Math.exp(e.deltaY * 0.001); };
function frame(now) {
  if (playing && period > 0) crankDeg = (crankDeg + (now - last) / 1000 / period * 360) % 360;
  last = now; slider.value = Math.floor(crankDeg); deg.textContent = Math.floor(crankDeg);
  const w = canvas.clientWidth * devicePixelRatio, h = canvas.clientHeight * devicePixelRatio;
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  gl.viewport(0, 0, w, h); gl.clearColor(1, 1, 1, 1); gl.enable(gl.DEPTH_TEST);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  const eye = [center[0] + dist * Math.cos(el) * Math.sin(az), center[1] + dist * Math.sin(el),
               center[2] + dist * Math.cos(el) * Math.cos(az)];
  const f = center.map((v, i) => v - eye[i]), fl = Math.hypot(...f); const fw = f.map(v => v / fl);
  let s = [fw[1] * 0 - fw[2] * 1, fw[2] * 0 - fw[0] * 0, fw[0] * 1 - fw[1] * 0]; const sl = Math.hypot(...s) || 1;
  s = s.map(v => v / sl); const u = [s[1] * fw[2] - s[2] * fw[1], s[2] * fw[0] - s[0] * fw[2], s[0] * fw[1] - s[1] * fw[0]];
  const view = new Float32Array([s[0], u[0], -fw[0], 0, s[1], u[1], -fw[1], 0, s[2], u[2], -fw[2], 0,
    -(s[0] * eye[0] + s[1] * eye[1] + s[2] * eye[2]), -(u[0] * eye[0] + u[1] * eye[1] + u[2] * eye[2]),
    fw[0] * eye[0] + fw[1] * eye[1] + fw[2] * eye[2], 1]);
  const near = dist / 50, far = dist * 4, t = 1 / Math.tan(0.35), a = w / h;
  const proj = new Float32Array([t / a, 0, 0, 0, 0, t, 0, 0, 0, 0, (far + near) / (near - far), -1,
                                 0, 0, 2 * far * near / (near - far), 0]);
  gl.uniformMatrix4fv(loc.viewproj, false, mul(proj, view)); gl.uniform3fv(loc.eye, eye);
  const time = crankDeg / 360 * period;
  for (const p of parts) {
    const me = meshes[p.node.mesh];
    const m = mul(rootM, trs(sample(p.tk, time, 3, p.t), sample(p.rk, time, 4, p.r), 1));
    gl.uniformMatrix4fv(loc.model, false, m); gl.uniform3fv(loc.color, me.color);
    gl.bindVertexArray(me.vao); gl.drawElements(gl.TRIANGLES, me.count, gl.UNSIGNED_INT, 0);
  }
  if (status.dataset.state !== "drawn") {
    status.dataset.state = "drawn"; status.dataset.parts = parts.length;
    status.textContent = `${parts.length} parts` + (period > 0 ? ", one crank turn" : "");
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);
</script></body></html>
"""
