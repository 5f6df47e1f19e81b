"""Engraved labels: on the part, at least 1 mm from every cut contour, or (too small a part) beside it."""

from __future__ import annotations

from pathlib import Path

import ezdxf
import numpy as np
import pytest

from cadgen.cad import laser_profiles
from cadgen.fabrication import Fabrication
from cadgen.mechfile import load_mechanism
from cadgen.writers.dxf import LABEL_MARGIN_MM, short_label, write_part
from solver.mechanism import LaserPart

DATA = Path(__file__).resolve().parent / "data" / "mechanisms"


def _loops(doc, layer):  # noqa: ANN001, ANN202
    return [np.array([(v.x, v.y) for v in ezdxf.path.make_path(e).flattening(0.01)])
            for e in doc.modelspace().query(f'LWPOLYLINE[layer=="{layer}"]')]


def _inside(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    from matplotlib.path import Path as MPath

    return MPath(poly).contains_points(pts)


def _seg_dist(pts: np.ndarray, poly: np.ndarray) -> float:
    """Smallest distance from points to a closed polyline's segments."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pk,sk->ps", pts, ab) - np.sum(a * ab, axis=1), 0, None) / np.maximum(
        np.sum(ab * ab, axis=1), 1e-12)
    t = np.clip(t, 0, 1)
    near = a[None] + t[:, :, None] * ab[None]
    return float(np.sqrt(np.min(np.sum((pts[:, None] - near) ** 2, axis=2))))


def label_problems(cuts: list[np.ndarray], labels: list[np.ndarray]) -> list[str]:
    """Why a part's label is not where it should be ([] when it is)."""
    if not labels:
        return ["no label"]
    pts = np.vstack(labels)
    outer = max(cuts, key=lambda c: np.ptp(c[:, 0]) * np.ptp(c[:, 1]))
    on = _inside(outer, pts)
    gap = min(_seg_dist(pts, c) for c in cuts)
    if on.all():
        holes = [c for c in cuts if c is not outer]
        if any(_inside(h, pts).any() for h in holes):
            return ["label over a hole"]
        return [] if gap >= LABEL_MARGIN_MM - 0.02 else [f"label {gap:.2f} mm from a contour"]
    if on.any():
        return ["label across the edge"]
    return [] if gap >= LABEL_MARGIN_MM - 0.02 else [f"label beside the part only {gap:.2f} mm from it"]


@pytest.fixture(scope="module")
def part_files(tmp_path_factory):
    out = tmp_path_factory.mktemp("parts")
    fab = Fabrication()
    profiles = laser_profiles(load_mechanism(DATA / "walker.json"), fab)
    files = {}
    for pid, prof in profiles.items():
        f = out / f"{pid.replace('/', '_')}.dxf"
        write_part(prof, f, fab.kerf_mm, fab.clearance_mm)
        files[pid] = (f, prof)
    return files


def test_every_part_has_a_label_clear_of_holes_and_edges(part_files):
    bad, beside = {}, []
    for pid, (f, _) in part_files.items():
        doc = ezdxf.readfile(f)
        cuts, labels = _loops(doc, "CUT"), _loops(doc, "ENGRAVE")
        problems = label_problems(cuts, labels)
        if problems:
            bad[pid] = problems
        outer = max(cuts, key=lambda c: np.ptp(c[:, 0]) * np.ptp(c[:, 1]))
        if labels and not _inside(outer, np.vstack(labels)).any():
            beside.append(pid)
    assert bad == {}
    mech = load_mechanism(DATA / "walker.json")  # every laser part and each limb's body plate (57: two cams)
    assert len(part_files) == sum(1 for _ in mech.parts_of(LaserPart)) + len(mech.limbs) == 57
    # Only parts with no 1.3 mm x text-wide place 1 mm clear of everything carry theirs beside: the cranks
    # (8 mm between holes) and 14-tooth gears (3 mm of wood between bore and tooth root). The rest, larger
    # gears included, are labelled on the part.
    small = [pid for pid, (_, prof) in part_files.items() if pid.endswith("/B") or prof.label.endswith(" z14")]
    assert set(beside) <= set(small), sorted(set(beside) - set(small))
    assert len(part_files) - len(beside) >= 30
    gears = [pid for pid, (_, prof) in part_files.items() if prof.kind == "gear" and not prof.label.endswith(" z14")]
    assert gears and not set(gears) & set(beside)


def test_the_check_sees_a_label_moved_onto_a_hole(part_files):
    f, _ = part_files["left_leg/m1/C"]
    doc = ezdxf.readfile(f)
    cuts, labels = _loops(doc, "CUT"), _loops(doc, "ENGRAVE")
    assert label_problems(cuts, labels) == []
    hole = min(cuts, key=lambda c: np.ptp(c[:, 0]))
    centre = np.vstack(labels).mean(axis=0)
    moved = [p - centre + hole.mean(axis=0) for p in labels]
    assert label_problems(cuts, moved) != []
    assert label_problems(cuts, [p + (0.0, 3.0) for p in labels]) != []  # pushed towards the long edge


def test_short_labels():
    assert short_label("left_leg/m1/B") == "LL m1B"
    assert short_label("right_arm/l2/plate") == "RA l2"
    assert short_label("left_arm/body_plate") == "LA body"
    assert short_label("crank/handle") == "crank handle"


@pytest.mark.parametrize("make", [
    lambda: __import__("cadgen.profiles", fromlist=["circle"]).circle(1.0, -2.0, 2.5),
    lambda: __import__("cadgen.profiles", fromlist=["circle"]).circle(1.0, -2.0, 2.5, ccw=False),
    lambda: __import__("cadgen.profiles", fromlist=["d_hole"]).d_hole(1.0, -2.0, 2.6, 2.08),
    lambda: __import__("cadgen.profiles", fromlist=["d_hole"]).d_hole(1.0, -2.0, 2.6, 2.08, 1.0),
], ids=["ccw circle", "cw circle", "D hole (major cw arc)", "turned D hole"])
def test_contour_points_follow_every_arc(make):
    """Sampled points (labels, nesting boxes, sheet pictures) lie on the arcs the DXF bulges describe."""
    from cadgen.profiles import contour_area, contour_points

    c = make()
    q = contour_points(c, 1.0)
    x, y = q[:, 0], q[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(contour_area(c), rel=1e-3)
    r = np.hypot(x - 1.0, y + 2.0)
    assert r.max() == pytest.approx(max(2.5, 2.6) if len(c) == 2 and c[0][2] else 2.6, abs=0.11)
    assert np.all(r <= 2.6 + 1e-9)


def test_every_dxf_says_the_kerf_is_applied_and_the_material(tmp_path):
    from cadgen.writers.laser import write_laser

    fab = Fabrication()
    profiles = laser_profiles(load_mechanism(DATA / "walker.json"), fab)
    sheets = write_laser(profiles, 600, 400, fab, tmp_path, material="birch_plywood", thickness_mm=3.0)
    files = sorted((tmp_path / "parts").glob("*.dxf")) + sorted((tmp_path / "sheets").glob("*.dxf"))
    assert len(files) == len(profiles) + len(sheets)
    for f in files:
        props = dict(ezdxf.readfile(f).header.custom_vars)
        assert f"kerf {fab.kerf_mm:g} mm ALREADY APPLIED" in props["cadgen_kerf"], f.name
        assert props["cadgen_material"] == "birch_plywood, 3 mm"
        assert "CUT" in props["cadgen_layers"] and "ENGRAVE" in props["cadgen_layers"]
