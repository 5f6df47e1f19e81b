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

from cadgen.profiles import Contour, Profile, contour_points
from cadgen_base.errors import InfeasibleDesignError

CUT, ENGRAVE = "CUT", "ENGRAVE"
RED, BLUE = 1, 5


def _new_doc() -> ezdxf.document.Drawing:
    doc = ezdxf.new("R2010", setup=False)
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


def _label_for(profile: Profile, contours: list[Contour]) -> list[np.ndarray]:
    """A small label placed on the part: centred on its bounding box, sized to fit."""
    x0, y0, x1, y1 = _bbox(contours)
    text = profile.label or profile.name
    h = min(2.5, 0.3 * (y1 - y0))
    loops = _label_polylines(text, h)
    if not loops:
        return []
    allp = np.vstack(loops)
    w = allp[:, 0].max() - allp[:, 0].min()
    scale = min(1.0, 0.8 * (x1 - x0) / max(w, 1e-9))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    mx, my = (allp[:, 0].max() + allp[:, 0].min()) / 2, (allp[:, 1].max() + allp[:, 1].min()) / 2
    # Keep the label off the holes: put it between the first hole and the middle for bars.
    return [np.column_stack([(p[:, 0] - mx) * scale + cx, (p[:, 1] - my) * scale + cy - 0.0]) for p in loops]


@dataclass(frozen=True)
class SheetLayout:
    """Parts placed on one sheet: (part id, angle, dx, dy) each."""

    index: int
    width: float
    height: float
    placements: tuple[tuple[str, float, float, float], ...]


def write_part(profile: Profile, path: Path, kerf: float, clearance: float) -> None:
    """One part's DXF: its cut contours (kerf-compensated) and its engraved label."""
    doc = _new_doc()
    contours = profile.contours(kerf, clearance)
    _add(doc.modelspace(), contours, _label_for(profile, contours) if profile.kind != "gear" else [])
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
        lab = _label_for(prof, contours) if prof.kind != "gear" else []
        cuts += [_transform(c, ang, dx, dy) for c in contours]
        ca, sa = math.cos(ang), math.sin(ang)
        labels += [np.column_stack([ca * p[:, 0] - sa * p[:, 1] + dx, sa * p[:, 0] + ca * p[:, 1] + dy]) for p in lab]
    return cuts, labels


def write_sheet(sheet: SheetLayout, profiles: dict[str, Profile], path: Path, kerf: float, clearance: float,
                drawing: tuple[list[Contour], list[np.ndarray]] | None = None) -> None:
    """One sheet's DXF: every placed part's contours and label (``drawing``: from :func:`sheet_drawing`)."""
    doc = _new_doc()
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
