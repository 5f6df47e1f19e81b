"""Offscreen picture of the assembly: a small z-buffer rasteriser in numpy.

No OpenGL, no display, nothing beyond numpy and Pillow (which matplotlib
already needs), so it runs the same in CI as on a laptop. Triangles are
projected orthographically, rasterised at twice the output size (edge
anti-aliasing by averaging), flat-shaded per face and outlined where one
part meets another or the background, like a technical illustration.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cadgen_base.errors import CadgenError

# Matplotlib's named colours of cadgen.cad.COLORS as RGB (0..1), without importing matplotlib here.
_NAMED = {
    "orange": (1.0, 0.647, 0.0), "royalblue": (0.255, 0.412, 0.882), "deepskyblue": (0.0, 0.749, 1.0),
    "burlywood": (0.871, 0.722, 0.529), "tan": (0.824, 0.706, 0.549), "silver": (0.753, 0.753, 0.753),
    "black": (0.15, 0.15, 0.15), "gray": (0.5, 0.5, 0.5), "gold": (1.0, 0.843, 0.0),
    "sienna": (0.627, 0.322, 0.176), "wheat": (0.961, 0.871, 0.702), "dimgray": (0.412, 0.412, 0.412),
    "lightgray": (0.827, 0.827, 0.827), "peru": (0.804, 0.522, 0.247), "ivory": (1.0, 1.0, 0.941),
}


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in body axes (mm) with one colour.

    Attributes:
        vertices: ``(n, 3)`` positions.
        triangles: ``(m, 3)`` vertex indices.
        color: RGB in 0..1 or a name of :data:`_NAMED`.
        faint: Drawn pale and almost unshaded (context behind the parts a picture is about).
        closed: A closed mesh with its triangles wound anticlockwise seen from outside: the faces turned
            away from the viewer are hidden by the others and not drawn (half the work).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float] | str
    faint: bool = False
    closed: bool = False


def _rgb(c: tuple[float, float, float] | str) -> np.ndarray:
    if isinstance(c, str):
        if c not in _NAMED:
            raise CadgenError(f"unknown colour {c!r}")
        c = _NAMED[c]
    return np.asarray(c, dtype=float)


def view_basis(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer (body axes: x forward, y left, z up)."""
    a, e = math.radians(azimuth_deg), math.radians(elevation_deg)
    toward = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return np.stack([right, up, toward])


def rasterize(meshes: list[Mesh], width: int, height: int, azimuth_deg: float = -50.0,
              elevation_deg: float = 22.0, margin: float = 0.04,
              view_points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Render to an RGB image and a part-index buffer (-1 where nothing is drawn).

    Args:
        view_points: Points (n, 3) the picture is framed on (default: the meshes' vertices); a series of
            pictures framed on the same points shares one scale and centre (the guide's steps).

    Returns:
        ``(image (height, width, 3) float in 0..1, ids (height, width) int)``.
    """
    if not meshes:
        raise CadgenError("nothing to render: no meshes")
    basis = view_basis(azimuth_deg, elevation_deg)
    tri_xyz = []
    tri_part = []
    for k, m in enumerate(meshes):
        v = np.asarray(m.vertices, dtype=float)
        t = np.asarray(m.triangles, dtype=np.int64)
        if t.size == 0:
            continue
        tri = v[t]
        if m.closed:  # a closed mesh's faces turned away are behind its others
            tri = tri[np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) @ basis[2] > 0]
        tri_xyz.append(tri)
        tri_part.append(np.full(len(tri), k, dtype=np.int32))
    xyz = np.concatenate(tri_xyz)  # (T, 3, 3)
    part = np.concatenate(tri_part)
    p = xyz @ basis.T  # screen right, up, depth (larger is nearer)
    frame = p[..., :2].reshape(-1, 2) if view_points is None else (np.asarray(view_points, float) @ basis.T)[:, :2]
    lo, hi = frame.min(axis=0), frame.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    scale = min(width * (1 - 2 * margin) / span[0], height * (1 - 2 * margin) / span[1])
    off = np.array([width, height]) / 2 - scale * (lo + hi) / 2
    sx = p[..., 0] * scale + off[0]
    sy = height - (p[..., 1] * scale + off[1])  # image rows grow downwards
    sz = p[..., 2]
    # Flat shading: a key light from the upper left of the viewer, plus ambient. Two-sided.
    nrm = np.cross(xyz[:, 1] - xyz[:, 0], xyz[:, 2] - xyz[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    light = basis.T @ np.array([-0.35, 0.5, 0.8])
    light /= np.linalg.norm(light)
    # A faint part (context drawn behind what a picture is about) is lit almost evenly: pale, not dark.
    floor = np.array([0.85 if m.faint else 0.38 for m in meshes])[part]
    shade = floor + (1 - floor) * np.abs(nrm @ light)
    colors = np.stack([_rgb(m.color) for m in meshes])
    tri_rgb = colors[part] * shade[:, None]

    zbuf = np.full(width * height, -np.inf)
    tbuf = np.full(width * height, -1, dtype=np.int64)
    # Depth as a plane over each triangle's screen area: z = a x + b y + c.
    ax, ay, bx, by, qx, qy = sx[:, 0], sy[:, 0], sx[:, 1], sy[:, 1], sx[:, 2], sy[:, 2]
    det = (bx - ax) * (qy - ay) - (qx - ax) * (by - ay)
    keep = np.abs(det) > 1e-9
    safe = np.where(keep, det, 1.0)
    dz1, dz2 = sz[:, 1] - sz[:, 0], sz[:, 2] - sz[:, 0]
    pa = (dz1 * (qy - ay) - dz2 * (by - ay)) / safe
    pb = (dz2 * (bx - ax) - dz1 * (qx - ax)) / safe
    pc = sz[:, 0] - pa * ax - pb * ay
    # Scanlines: every row whose pixel centre line crosses a triangle, then the run of pixel centres
    # between the row's crossings with the triangle's edges. Work grows with the pixels covered.
    r0 = np.maximum(np.ceil(sy.min(axis=1) - 0.5), 0).astype(np.int64)
    r1 = np.minimum(np.floor(sy.max(axis=1) - 0.5), height - 1).astype(np.int64)
    nrows = np.where(keep, np.maximum(r1 - r0 + 1, 0), 0)
    tri_ids = np.flatnonzero(nrows)
    cum = np.cumsum(nrows[tri_ids])
    splits = np.unique(np.concatenate([[0], np.searchsorted(cum, np.arange(1, 1 + cum[-1] // 500_000) * 500_000
                                                            if cum.size else []), [tri_ids.size]]))
    for start, stop in zip(splits[:-1], splits[1:]):  # chunks of about 500k rows
        tid = tri_ids[start:stop]
        cnt = nrows[tid]
        t = np.repeat(tid, cnt)
        first = np.repeat(np.cumsum(cnt) - cnt, cnt)
        row = r0[t] + (np.arange(t.size) - first)
        yc = row + 0.5
        xl = np.full(t.size, np.inf)
        xr = np.full(t.size, -np.inf)
        for e0, e1 in ((0, 1), (1, 2), (2, 0)):
            xa, ya, xb, yb = sx[t, e0], sy[t, e0], sx[t, e1], sy[t, e1]
            lo_y, hi_y = np.minimum(ya, yb), np.maximum(ya, yb)
            hit = (yc >= lo_y) & (yc <= hi_y) & (hi_y > lo_y)
            x = xa + (yc - ya) * (xb - xa) / np.where(hit, yb - ya, 1.0)
            xl = np.where(hit, np.minimum(xl, x), xl)
            xr = np.where(hit, np.maximum(xr, x), xr)
        c0 = np.maximum(np.ceil(xl - 0.5), 0)
        c1 = np.minimum(np.floor(xr - 0.5), width - 1)
        run = np.where(np.isfinite(c0) & np.isfinite(c1), np.maximum(c1 - c0 + 1, 0), 0).astype(np.int64)
        ok = run > 0
        t, row, c0, run = t[ok], row[ok], c0[ok].astype(np.int64), run[ok]
        ft = np.repeat(t, run)
        fr = np.repeat(row, run)
        firstc = np.repeat(np.cumsum(run) - run, run)
        fc = np.repeat(c0, run) + (np.arange(ft.size) - firstc)
        depth = pa[ft] * (fc + 0.5) + pb[ft] * (fr + 0.5) + pc[ft]
        pix = fr * width + fc
        np.maximum.at(zbuf, pix, depth)
        win = depth >= zbuf[pix]
        tbuf[pix[win]] = ft[win]
    img = np.ones((width * height, 3))
    drawn = tbuf >= 0
    img[drawn] = tri_rgb[tbuf[drawn]]
    ids = np.full(width * height, -1, dtype=np.int64)
    ids[drawn] = part[tbuf[drawn]]
    return img.reshape(height, width, 3), ids.reshape(height, width)


def render_png(meshes: list[Mesh], path: Path | io.BytesIO, width: int = 1000, height: int = 700,
               title: str | None = None, azimuth_deg: float = -50.0, elevation_deg: float = 22.0,
               view_points: np.ndarray | None = None) -> Path | io.BytesIO:
    """Render ``meshes`` to a PNG file or buffer (rasterised at twice the size, then averaged down)."""
    from PIL import Image, ImageDraw

    ss = 2
    img, ids = rasterize(meshes, width * ss, height * ss, azimuth_deg, elevation_deg, view_points=view_points)
    # Outlines where the part changes (or the background starts): a dark line one sample wide.
    edge = np.zeros(ids.shape, dtype=bool)
    edge[:, 1:] |= ids[:, 1:] != ids[:, :-1]
    edge[1:, :] |= ids[1:, :] != ids[:-1, :]
    img[edge] *= 0.35
    img = img.reshape(height, ss, width, ss, 3).mean(axis=(1, 3))
    out = Image.fromarray(np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8), "RGB")
    if title:
        ImageDraw.Draw(out).text((12, 10), title, fill=(40, 40, 40))
    if isinstance(path, io.BytesIO):
        out.save(path, format="PNG")
        return path
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out.save(path, optimize=True)
    return path


def assembly_meshes(instances: list, manifolds: list, pose: int = 0) -> list[Mesh]:
    """The parts' meshes placed at one sampled crank angle, coloured by kind as in the STEP.

    Args:
        instances: :class:`cadgen.cad.Instance` objects (placements per angle).
        manifolds: Their meshes in their own frames (:func:`cadgen.collide.part_manifolds`).
        pose: Index of the crank angle in the instances' placements.
    """
    from cadgen.cad import COLORS

    out = []
    for inst, man in zip(instances, manifolds):
        mesh = man.to_mesh()
        v = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
        m = inst.matrices[pose]
        tri = np.asarray(mesh.tri_verts, dtype=np.int64)
        if np.linalg.det(m[:3, :3]) < 0:
            tri = tri[:, ::-1]  # a mirroring placement turns the winding over: turned back, it faces out
        out.append(Mesh(v @ m[:3, :3].T + m[:3, 3], tri, COLORS.get(inst.kind, "gray"), closed=True))
    return out
