"""DXF for the laser cutter: one file per part, and all parts nested on sheets.

Every contour is a closed LWPOLYLINE in millimetres (``$INSUNITS`` 4), arcs
as bulges, no SPLINE: cut contours on layer ``CUT`` in red, part labels on
layer ``ENGRAVE`` in blue (the label text turned into closed outline
polylines, so laser software that ignores TEXT still engraves it). Kerf
compensation: outer contours out, holes in, by half the kerf.

Sheets are packed with ``rectpack`` (MaxRects, best short-side fit, 90 degree
rotation allowed) on the catalogue's sheet size with a gap between parts;
it packs bounding rectangles, which for bars and plates wastes little.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import ezdxf
import numpy as np

from cadgen.profiles import Contour, Profile, contour_points, point_in_polygon
from cadgen_base.errors import InfeasibleDesignError

CUT, ENGRAVE = "CUT", "ENGRAVE"
RED, BLUE = 1, 5


def fabrication_notes(kerf: float, material: str | None = None, thickness_mm: float | None = None
                      ) -> dict[str, str]:
    """What the laser operator must know, written into every DXF's header (custom properties)."""
    notes = {
        "cadgen_kerf": f"kerf {kerf:g} mm ALREADY APPLIED: cut on the line, the laser program must not offset again",
        "cadgen_layers": f"layer {CUT} (red, colour 1): cut through; layer {ENGRAVE} (blue, colour 5): engrave",
        "cadgen_units": "millimetres",
    }
    if material is not None and thickness_mm is not None:
        notes["cadgen_material"] = f"{material}, {thickness_mm:g} mm"
    return notes


def _new_doc(notes: dict[str, str] | None = None) -> ezdxf.document.Drawing:
    doc = ezdxf.new("R2010", setup=False)
    for tag, value in (notes or {}).items():
        doc.header.custom_vars.append(tag, value)
    doc.units = ezdxf.units.MM
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    doc.layers.add(CUT, color=RED)
    doc.layers.add(ENGRAVE, color=BLUE)
    return doc


@lru_cache(maxsize=512)
def _label_polylines(text: str, height: float) -> list[np.ndarray]:
    """The text's glyph outlines as closed point loops (DejaVu Sans, via ezdxf's text2path); cached."""
    from ezdxf.addons import text2path
    from ezdxf.fonts import fonts

    face = fonts.FontFace(family="DejaVu Sans")
    out = []
    for path in text2path.make_paths_from_str(text, face, size=height):
        for sub in path.sub_paths():
            pts = np.array([(v.x, v.y) for v in sub.flattening(0.02)])
            if len(pts) >= 3:
                out.append(pts)
    return out


def _transform(c: Contour, angle: float, dx: float, dy: float) -> Contour:
    ca, sa = math.cos(angle), math.sin(angle)
    return [(ca * x - sa * y + dx, sa * x + ca * y + dy, b) for x, y, b in c]


def _add(msp, contours: list[Contour], labels: list[np.ndarray]) -> None:  # noqa: ANN001
    for c in contours:
        msp.add_lwpolyline([(x, y, 0, 0, b) for x, y, b in c], format="xyseb", close=True,
                           dxfattribs={"layer": CUT, "color": RED})
    for pts in labels:
        msp.add_lwpolyline([(float(x), float(y)) for x, y in pts], format="xy", close=True,
                           dxfattribs={"layer": ENGRAVE, "color": BLUE})


def _bbox(contours: list[Contour]) -> tuple[float, float, float, float]:
    pts = np.vstack([contour_points(c) for c in contours])
    return float(pts[:, 0].min()), float(pts[:, 1].min()), float(pts[:, 0].max()), float(pts[:, 1].max())


LABEL_MARGIN_MM = 1.0  # every label stays this far from every cut contour
LABEL_HEIGHTS_MM = (2.5, 2.0, 1.6, 1.3)  # tried in turn; below 1.3 mm a laser's engraving is not readable


def short_label(pid: str) -> str:
    """A short engraved label for a part id: ``left_leg/m1/B`` -> ``LL m1B``, ``right_arm/l2/plate`` -> ``RA l2``."""
    limb, _, rest = pid.partition("/")
    code = {"left_leg": "LL", "right_leg": "RL", "left_arm": "LA", "right_arm": "RA"}.get(limb)
    if code is None:
        return pid.replace("/", " ")
    for long, short in (("/plate", ""), ("body_plate", "body"), ("bearing_plate", "bearing"), ("drive/", "")):
        rest = rest.replace(long, short)
    if "_idler/" in rest:  # a belt's tensioner: ``m1/Q_idler/stud/nuts`` -> ``m1Q idler stud nuts``
        head, _, tail = rest.partition("_idler/")
        tail = "" if tail == "idler" else " " + tail.replace("/", " ")
        return f"{code} {head.replace('/', '')} idler{tail}".replace("belt idler", "drive idler")
    head, _, fitting = rest.partition("/")
    if "/" in fitting:  # a fitting on an axle (``m1/axle_D/collar_top`` -> ``m1axle_D collar top``)
        axle, _, what = fitting.rpartition("/")
        return f"{code} {head}{axle.replace('/', '')} {what.replace('_', ' ')}"
    return f"{code} {rest.replace('/', '')}"


def label_on_part(text: str, contours: list[Contour], margin: float = LABEL_MARGIN_MM) -> list[np.ndarray] | None:
    """The label's outline loops placed on the part, at least ``margin`` from every contour, or None.

    The largest of :data:`LABEL_HEIGHTS_MM` that fits is used, horizontal or turned 90 degrees, at the
    place nearest the part's centre: every candidate box is checked against the contours sampled every
    0.2 mm (so the margin holds to that), and its centre must lie inside the outline and outside the holes.
    """
    outer = contour_points(contours[0], 2.0)
    holes = [contour_points(c, 2.0) for c in contours[1:]]
    dense = np.vstack([_densify(p, 0.2) for p in [outer] + holes])
    x0, y0 = outer.min(axis=0)
    x1, y1 = outer.max(axis=0)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    for h in LABEL_HEIGHTS_MM:
        loops = _label_polylines(text, h)
        if not loops:
            return []
        allp = np.vstack(loops)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        w, th = float(hi[0] - lo[0]), float(hi[1] - lo[1])
        best = None
        for turned in (False, True):
            bw, bh = (th, w) if turned else (w, th)
            if bw + 2 * margin > x1 - x0 or bh + 2 * margin > y1 - y0:
                continue
            step = max(0.5, min(x1 - x0, y1 - y0) / 40)
            xs = np.arange(x0 + margin + bw / 2, x1 - margin - bw / 2 + 1e-9, step)
            ys = np.arange(y0 + margin + bh / 2, y1 - margin - bh / 2 + 1e-9, step)
            gx, gy = np.meshgrid(xs, ys)
            cand = np.column_stack([gx.ravel(), gy.ravel()])
            cand = cand[np.argsort((cand[:, 0] - cx) ** 2 + (cand[:, 1] - cy) ** 2, kind="stable")]
            for chunk in range(0, len(cand), 256):
                c = cand[chunk:chunk + 256]
                if best is not None and (c[0, 0] - cx) ** 2 + (c[0, 1] - cy) ** 2 >= best[0]:
                    break
                # Distance from every contour point to every candidate box, (candidates, points).
                ddx = np.maximum(np.abs(dense[None, :, 0] - c[:, None, 0]) - bw / 2, 0.0)
                ddy = np.maximum(np.abs(dense[None, :, 1] - c[:, None, 1]) - bh / 2, 0.0)
                ok = np.min(ddx * ddx + ddy * ddy, axis=1) >= margin * margin
                found = False
                for px, py in c[ok]:
                    if not point_in_polygon(outer, px, py) or any(point_in_polygon(hp, px, py) for hp in holes):
                        continue
                    d2 = (px - cx) ** 2 + (py - cy) ** 2
                    if best is None or d2 < best[0]:
                        best = (d2, float(px), float(py), turned)
                    found = True
                    break
                if found:
                    break
        if best is not None:
            _, px, py, turned = best
            mid = (lo + hi) / 2
            out = []
            for p in loops:
                q = p - mid
                if turned:
                    q = np.column_stack([-q[:, 1], q[:, 0]])
                out.append(q + (px, py))
            return out
    return None


def label_beside(text: str, contours: list[Contour], gap: float = LABEL_MARGIN_MM) -> list[np.ndarray]:
    """The label below the part's outline (for parts too small to carry it): engraved on the sheet."""
    outer = contour_points(contours[0], 2.0)
    x0, y0 = outer.min(axis=0)
    x1 = outer[:, 0].max()
    loops = _label_polylines(text, LABEL_HEIGHTS_MM[-1])
    if not loops:
        return []
    allp = np.vstack(loops)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    shift = np.array([(x0 + x1) / 2 - (lo[0] + hi[0]) / 2, y0 - gap - hi[1]])
    return [p + shift for p in loops]


def _densify(pts: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` mm or closer along the closed polyline."""
    a, b = pts, np.roll(pts, -1, axis=0)
    k = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int))
    seg = np.repeat(np.arange(len(pts)), k)
    t = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    return a[seg] + t[:, None] * (b[seg] - a[seg])


_PLACED: dict[tuple, list[np.ndarray] | None] = {}


def _placed_label(text: str, contours: list[Contour]) -> list[np.ndarray] | None:
    # The same part is labelled for its own DXF, for nesting and for its sheet: place it once.
    key = (text, tuple(tuple(c) for c in contours))
    if key not in _PLACED:
        if len(_PLACED) > 4096:
            _PLACED.clear()
        _PLACED[key] = label_on_part(text, contours)
    return _PLACED[key]


def _label_for(profile: Profile, contours: list[Contour]) -> list[np.ndarray]:
    """The part's engraving: its timing marks, and its label on it, clear of holes, edges and marks, or (too
    small) beside it."""
    text = short_label(profile.name)
    marks = [[(x, y, 0.0) for x, y in m] for m in profile.marks]
    on = _placed_label(text, contours + marks)
    return [np.asarray(m, dtype=float) for m in profile.marks] + (
        on if on is not None else label_beside(text, contours))


def label_room_mm(profile: Profile, kerf: float, clearance: float) -> float:
    """Extra height below the part that its label needs on the sheet (0 when it fits on the part)."""
    marks = [[(x, y, 0.0) for x, y in m] for m in profile.marks]
    if _placed_label(short_label(profile.name), profile.contours(kerf, clearance) + marks) is not None:
        return 0.0
    return LABEL_MARGIN_MM + 1.2 * LABEL_HEIGHTS_MM[-1]


@dataclass(frozen=True)
class SheetLayout:
    """Parts placed on one sheet: (part id, angle, dx, dy) each."""

    index: int
    width: float
    height: float
    placements: tuple[tuple[str, float, float, float], ...]


def write_part(profile: Profile, path: Path, kerf: float, clearance: float,
               notes: dict[str, str] | None = None) -> None:
    """One part's DXF: its cut contours (kerf-compensated) and its engraved label."""
    doc = _new_doc(notes if notes is not None else fabrication_notes(kerf))
    contours = profile.contours(kerf, clearance)
    _add(doc.modelspace(), contours, _label_for(profile, contours))
    doc.saveas(path)


def nest(profiles: list[Profile], width: float, height: float, gap: float, kerf: float,
         clearance: float) -> list[SheetLayout]:
    """Pack the parts' bounding boxes on as few sheets as rectpack finds.

    Raises:
        InfeasibleDesignError: A part is larger than the sheet.
    """
    import rectpack

    sizes = {}
    for p in profiles:
        x0, y0, x1, y1 = _bbox(p.contours(kerf, clearance))
        y0 -= label_room_mm(p, kerf, clearance)  # a label that does not fit on the part goes below it
        w, h = x1 - x0 + gap, y1 - y0 + gap
        if min(w, h) > min(width, height) or max(w, h) > max(width, height):
            raise InfeasibleDesignError(f"laser part {p.name} ({w - gap:.0f} x {h - gap:.0f} mm) does not fit the "
                                        f"{width:.0f} x {height:.0f} mm sheet; choose a larger fabrication.sheet",
                                        field="fabrication.sheet")
        sizes[p.name] = (x0, y0, w, h)
    packer = rectpack.newPacker(mode=rectpack.PackingMode.Offline, bin_algo=rectpack.PackingBin.BFF,
                                pack_algo=rectpack.MaxRectsBssf, sort_algo=rectpack.SORT_AREA, rotation=True)
    scale = 100  # rectpack works in integers: 0.01 mm
    for name, (_, _, w, h) in sizes.items():
        packer.add_rect(int(math.ceil(w * scale)), int(math.ceil(h * scale)), rid=name)
    for _ in range(len(profiles)):
        packer.add_bin(int((width - gap) * scale), int((height - gap) * scale))
    packer.pack()
    sheets: dict[int, list] = {}
    for b, x, y, w, h, rid in packer.rect_list():
        x0, y0, pw, ph = sizes[rid]
        rotated = (abs(w - math.ceil(pw * scale)) > 1) and (abs(w - math.ceil(ph * scale)) <= 1)
        gx, gy = x / scale + gap, y / scale + gap
        if rotated:  # rotate 90 degrees: (x, y) -> (-y, x), then shift into the slot
            x1, y1 = x0 + pw - gap, y0 + ph - gap
            sheets.setdefault(b, []).append((rid, math.pi / 2, gx + y1, gy - x0))
        else:
            sheets.setdefault(b, []).append((rid, 0.0, gx - x0, gy - y0))
    placed = sum(len(v) for v in sheets.values())
    if placed != len(profiles):
        raise InfeasibleDesignError(f"only {placed} of {len(profiles)} parts could be nested on the sheets",
                                    field="fabrication.sheet")
    return [SheetLayout(i, width, height, tuple(v)) for i, (_, v) in enumerate(sorted(sheets.items()))]


def sheet_drawing(sheet: SheetLayout, profiles: dict[str, Profile], kerf: float, clearance: float
                  ) -> tuple[list[Contour], list[np.ndarray]]:
    """Every placed part's cut contours and label loops, moved to their place on the sheet."""
    cuts: list[Contour] = []
    labels: list[np.ndarray] = []
    for rid, ang, dx, dy in sheet.placements:
        prof = profiles[rid]
        contours = prof.contours(kerf, clearance)
        lab = _label_for(prof, contours)
        cuts += [_transform(c, ang, dx, dy) for c in contours]
        ca, sa = math.cos(ang), math.sin(ang)
        labels += [np.column_stack([ca * p[:, 0] - sa * p[:, 1] + dx, sa * p[:, 0] + ca * p[:, 1] + dy]) for p in lab]
    return cuts, labels


def write_sheet(sheet: SheetLayout, profiles: dict[str, Profile], path: Path, kerf: float, clearance: float,
                drawing: tuple[list[Contour], list[np.ndarray]] | None = None,
                notes: dict[str, str] | None = None) -> None:
    """One sheet's DXF: every placed part's contours and label (``drawing``: from :func:`sheet_drawing`)."""
    doc = _new_doc(notes if notes is not None else fabrication_notes(kerf))
    cuts, labels = drawing or sheet_drawing(sheet, profiles, kerf, clearance)
    _add(doc.modelspace(), cuts, labels)
    doc.saveas(path)


def render_sheet(drawing: tuple[list[Contour], list[np.ndarray]], path_png: Path, width: float, height: float,
                 title: str) -> None:
    """A PNG of a sheet (cut in red, engrave in blue), for the report; drawn from what its DXF holds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    cuts, labels = drawing
    fig, ax = plt.subplots(figsize=(10, 10 * height / width))
    ax.add_patch(plt.Rectangle((0, 0), width, height, fill=False, color="0.5", lw=1))
    lines = [np.vstack([pts, pts[:1]]) for pts in (contour_points(c, 5.0) for c in cuts)]
    lines += [np.vstack([p, p[:1]]) for p in labels]
    colors = ["red"] * len(cuts) + ["blue"] * len(labels)
    ax.add_collection(LineCollection(lines, colors=colors, linewidths=0.5))  # one artist: fast to draw
    ax.set_aspect("equal")
    ax.set_xlim(-5, width + 5)
    ax.set_ylim(-5, height + 5)
    ax.set_title(f"{title}: {width:.0f} x {height:.0f} mm")
    fig.tight_layout()
    fig.savefig(path_png, dpi=80)
    plt.close(fig)
