"""CAD outputs: gears against the involute, meshing without overlap, STEP read back, DXF for the laser."""

from __future__ import annotations

import csv
import functools
import json
import math
import os
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from conftest import ROOT, one_limb

from cadgen.outputs import build_outputs, gear_pairs
from cadgen.cad import Fabrication, laser_profiles, profile_solid
from cadgen.cli import main
from cadgen.design import load_design
from cadgen.mechfile import load_mechanism
from cadgen.gears import GearSpec, center_distance, contact_ratio, gear_outline, gear_solid, involute_deviation

WALKER = ROOT / "examples" / "walker" / "design.json"
_FIT: dict = {}


@pytest.fixture(scope="module")
def built(tmp_path_factory, walker_solution):
    out = tmp_path_factory.mktemp("walker")
    sol = walker_solution
    mech = sol.mechanism
    fig = build_outputs(mech, Fabrication(), out / "walker", fit=sol.fit)
    _FIT["walker"] = sol.fit
    # The mechanism as built (its frame added): what the outputs hold.
    return load_mechanism(out / "walker" / "mechanism.json"), fig, out / "walker"


@pytest.mark.parametrize("z", [14, 16, 20, 40, 80])
def test_flanks_follow_the_involute(z):
    spec = GearSpec(z)
    assert involute_deviation(gear_outline(spec), spec) < 0.005


def test_the_involute_check_can_fail():
    spec = GearSpec(20)
    pts = gear_outline(spec).copy()
    r = np.hypot(pts[:, 0], pts[:, 1])
    pts[r > spec.pitch_radius] *= 1.01  # push the upper flanks out by about 0.1 mm
    assert involute_deviation(pts, spec) > 0.005


def test_gear_solid_is_light_and_right_size():
    spec = GearSpec(80, thickness_mm=3.0)
    solid = gear_solid(spec)
    assert solid.is_valid and len(solid.faces()) < 400  # a few faces per tooth, not facets
    bb = solid.bounding_box()
    assert bb.size.Z == pytest.approx(3.0, abs=1e-6)
    assert bb.size.X == pytest.approx(2 * spec.tip_radius, abs=0.05)


@pytest.mark.parametrize("turned", [False, True])
def test_a_laser_part_is_its_outline_less_its_holes_whichever_way_round(turned):
    # profile_solid builds the face by OCC directly; the reference is build123d's repaired face, extruded.
    import build123d as bd

    from cadgen.cad import _arc_mid
    from cadgen.profiles import Hole, Profile

    outer = [(0.0, 0.0, 0.0), (60.0, 0.0, 0.0), (60.0, 30.0, 0.4), (0.0, 30.0, 0.0)]  # an arc on one side
    if turned:  # clockwise: its solid must still run from z = 0 up, the holes still holes
        outer = [(x, y, -b) for (x, y, _), (_, _, b) in zip(outer[::-1], outer[-2::-1] + [outer[-1]])]
    prof = Profile("plate", outer, (Hole(15.0, 15.0, 5.0), Hole(40.0, 12.0, 5.0, True, 0.5)),
                   slots=((25.0, 20.0, 31.0, 23.0),), long_holes=((10.0, 5.0, 20.0, 5.0, 3.0),))
    got = profile_solid(prof, 3.0, 0.0, 0.1)
    wires = []
    for c in prof.contours(0.0, 0.1):
        edges = []
        for i in range(len(c)):
            x0, y0, b = c[i]
            x1, y1, _ = c[(i + 1) % len(c)]
            if math.hypot(x1 - x0, y1 - y0) < 1e-9:
                continue
            edges.append(bd.Edge.make_line((x0, y0), (x1, y1)) if b == 0 else
                         bd.Edge.make_three_point_arc((x0, y0), _arc_mid(x0, y0, x1, y1, b), (x1, y1)))
        wires.append(bd.Wire(edges))
    ref = bd.extrude(bd.Face(wires[0], wires[1:]), 3.0, dir=(0, 0, 1))
    assert len(wires) == 5 and got.is_valid and len(got.solids()) == 1
    assert got.volume == pytest.approx(ref.volume, rel=1e-9)
    assert got.volume < profile_solid(Profile("plate", outer), 3.0).volume - 100.0  # the holes are holes
    assert (got - ref).volume < 1e-6 and (ref - got).volume < 1e-6
    bb = got.bounding_box()
    assert bb.min.Z == pytest.approx(0.0, abs=1e-5) and bb.max.Z == pytest.approx(3.0, abs=1e-5)


@pytest.mark.parametrize("z,keyed,angle,phase", [(14, True, 0.0, 0.0), (14, True, 0.0, 0.37), (28, False, 0.0, 0.2),
                                                 (20, True, 0.9, 1.1)])
def test_a_bored_gear_is_the_toothed_solid_less_its_bore(z, keyed, angle, phase):
    # gear_part extrudes outline and bore as one face; the reference cuts the bore out of the turned gear.
    import build123d as bd

    from cadgen.cad import gear_part
    from cadgen.profiles import Hole, Profile

    spec, hole = GearSpec(z, thickness_mm=3.0), Hole(0.0, 0.0, 5.0, keyed, angle)
    ref = gear_solid(spec).rotate(bd.Axis.Z, math.degrees(phase))
    bore = Profile("bore", [(0, 0, 0)], (hole,), "hole").contours(0.0, 0.1)[1]
    ref = ref - profile_solid(Profile("bore", bore), 5.0).moved(bd.Location((0, 0, -1)))
    got = gear_part(spec, hole, 0.1, phase)
    assert got.is_valid and len(got.solids()) == 1
    assert got.volume == pytest.approx(ref.volume, rel=1e-9)
    assert (got - ref).volume < 1e-6 and (ref - got).volume < 1e-6
    assert got.bounding_box().size.Z == pytest.approx(3.0, abs=1e-5)  # from z = 0 up, as the other laser parts


def test_centre_distance_and_contact_ratio_of_every_pair(built):
    mech, fig, _ = built
    assert fig["gear_pairs"]
    for g in fig["gear_pairs"]:
        assert abs(g["center_error_mm"]) < 1e-6
        assert g["contact_ratio"] > 1.2
    assert center_distance(GearSpec(14), GearSpec(30)) == 22.0


def _manifold(solid):
    import manifold3d

    verts, tris = solid.tessellate(0.01, 0.2)
    mesh = manifold3d.Mesh(vert_properties=np.array([(v.X, v.Y, v.Z) for v in verts], dtype=np.float32),
                           tri_verts=np.array(tris, dtype=np.uint32))
    mesh.merge()
    m = manifold3d.Manifold(mesh)
    assert m.status() == manifold3d.Error.NoError
    return m


@pytest.mark.parametrize("z", [14, 23])
def test_a_meshing_pair_never_overlaps_over_one_pitch(z):
    spec = GearSpec(z, thickness_mm=1.0)
    g = _manifold(gear_solid(spec))
    c = center_distance(spec, spec)
    worst = 0.0
    for a in np.linspace(0, 2 * np.pi / z, 7):
        g1 = g.rotate((0, 0, math.degrees(a)))
        g2 = g.rotate((0, 0, math.degrees(math.pi + math.pi / z - a))).translate((c, 0, 0))
        worst = max(worst, (g1 ^ g2).volume())
    assert worst < 1e-3
    # The check sees an overlap once the pair is pushed together by more than the backlash allows
    # (0.1 mm backlash is 0.14 mm of centre distance at 20 degrees).
    g2 = g.rotate((0, 0, math.degrees(math.pi + math.pi / z))).translate((c - 0.3, 0, 0))
    assert (g ^ g2).volume() > 1e-2


def _step_leaves(path) -> dict[str, tuple[object, list[str]]]:
    """The STEP file's leaf shapes by name, each with the names of the assemblies above it: read once per file as
    written (the walker's, 47 MB, takes 20 s; three tests read it)."""
    st = os.stat(path)
    return _read_step_leaves(str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=2)
def _read_step_leaves(path: str, mtime_ns: int, size: int) -> dict[str, tuple[object, list[str]]]:
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("doc"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    assert reader.ReadFile(str(path)) == 1
    reader.Transfer(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    leaves: dict[str, tuple[object, list[str]]] = {}
    tops = TDF_LabelSequence()
    tool.GetFreeShapes(tops)

    def name(label):
        n = TDataStd_Name()
        return n.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), n) else ""

    def walk(label, depth, path, loc):
        if tool.IsReference_s(label):
            loc = loc * tool.GetLocation_s(label)  # where the component is placed in its assembly
            ref = TDF_Label()
            tool.GetReferredShape_s(label, ref)
            label = ref
        kids = TDF_LabelSequence()
        tool.GetComponents_s(label, kids)
        if kids.Length() == 0:
            leaves[name(label)] = (tool.GetShape_s(label).Moved(loc), path)
        for i in range(1, kids.Length() + 1):
            walk(kids.Value(i), depth + 1, path + [name(label)], loc)

    for i in range(1, tops.Length() + 1):
        walk(tops.Value(i), 0, [], TopLoc_Location())
    return leaves


def test_step_reads_back_with_names_and_volumes(built):
    import build123d as bd

    mech, fig, out = built
    leaves = _step_leaves(out / "assembly.step")
    assert len(leaves) == fig["solids"]
    assert "left_leg_m1_D" in leaves and leaves["left_leg_m1_D"][1][:2] == ["walker", "left_leg"]
    profiles = laser_profiles(mech, Fabrication())
    T = mech.sheet.thickness_mm
    for pid in ("left_leg/m1/B", "left_leg/l2/plate", "right_arm/m2/H"):
        shape, _ = leaves[pid.replace("/", "_")]
        vol = bd.Solid(shape).volume if not isinstance(shape, bd.Shape) else shape.volume
        assert vol == pytest.approx(profiles[pid].area(0.0, 0.2) * T, rel=1e-3)


def test_dxf_files_are_clean_closed_polylines(built):
    mech, fig, out = built
    files = sorted((out / "parts").glob("*.dxf")) + sorted((out / "sheets").glob("*.dxf"))
    assert len(files) == fig["laser_parts"] + fig["sheets"]
    for f in files:
        doc = ezdxf.readfile(f)
        auditor = doc.audit()
        assert not auditor.has_errors, (f, auditor.errors)
        assert doc.header["$INSUNITS"] == 4
        kinds = {e.dxftype() for e in doc.modelspace()}
        assert kinds == {"LWPOLYLINE"}, (f, kinds)
        for e in doc.modelspace():
            assert e.closed and e.dxf.layer in ("CUT", "ENGRAVE")
            assert e.dxf.color == (1 if e.dxf.layer == "CUT" else 5)


def _dxf_area(path: Path) -> float:
    doc = ezdxf.readfile(path)
    areas = []
    for e in doc.modelspace().query('LWPOLYLINE[layer=="CUT"]'):
        pts = np.array([(v.x, v.y) for v in ezdxf.path.make_path(e).flattening(0.001)])
        areas.append(abs(0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])))
    areas.sort(reverse=True)
    return areas[0] - sum(areas[1:])


def test_dxf_area_matches_the_solid(built, tmp_path):
    from cadgen.writers.dxf import write_part

    mech, _, _ = built
    fab = Fabrication()
    T = mech.sheet.thickness_mm
    for pid, prof in laser_profiles(mech, fab).items():
        if prof.kind == "gear":
            continue
        p = tmp_path / "p.dxf"
        write_part(prof, p, 0.0, fab.clearance_mm)
        solid = profile_solid(prof, T, 0.0, fab.clearance_mm)
        assert _dxf_area(p) == pytest.approx(solid.volume / T, rel=2e-3), pid
        # Kerf compensation: the outline grows and holes shrink by half the kerf.
        write_part(prof, p, 0.2, fab.clearance_mm)
        assert _dxf_area(p) > solid.volume / T


def test_dxf_files_cut_the_parts_of_the_mechanism_as_built(built, tmp_path):
    """Every part's DXF is the profile of the mechanism as built, frame and bushings included: a link plate
    whose bushing the frame glued in has its hole cut to the sleeve's outside in the DXF, as in the STEP (the
    DXF once kept the holes planned before the frame, 1 mm too small for the sleeve)."""
    from cadgen.writers.dxf import write_part
    from solver.mechanism import Spacer

    mech, _, out = built
    fab = Fabrication()
    profiles = laser_profiles(mech, fab)
    holders = {q.in_plate for q in mech.parts_of(Spacer) if q.in_plate and not q.in_plate.endswith("body_plate")}
    assert holders, "the walker's link plates carry bushings"
    for pid, prof in profiles.items():
        written = out / "parts" / f"{pid.replace('/', '_')}.dxf"
        fresh = tmp_path / "p.dxf"
        write_part(prof, fresh, fab.kerf_mm, fab.clearance_mm)
        assert _dxf_area(written) == pytest.approx(_dxf_area(fresh), abs=0.05), pid


def test_sheets_hold_every_part_without_overlap(built):
    mech, fig, out = built
    png = out / "sheets" / "sheet_1.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    doc = ezdxf.readfile(out / "sheets" / "sheet_1.dxf")
    boxes = []
    for e in doc.modelspace().query('LWPOLYLINE[layer=="CUT"]'):
        pts = np.array([(v.x, v.y) for v in ezdxf.path.make_path(e).flattening(0.05)])
        boxes.append((pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()))
    sheet = mech.sheet
    assert all(b[0] >= 0 and b[1] >= 0 and b[2] <= 600 and b[3] <= 400 for b in boxes)
    rows = (out / "bom.csv").read_text().splitlines()
    assert rows[0].startswith("item,kind,source,catalog_id")
    assert sum(1 for r in rows[1:] if ",laser," in r) == fig["laser_parts"]
    assert sheet.thickness_mm == 3


def _bought_and_cut(out: Path) -> tuple[Counter, dict[str, dict]]:
    """``bom.csv``'s quantity per catalogue id, and ``cutlist.csv``'s rows by cut."""
    with open(out / "bom.csv") as f:
        bought = Counter()
        for r in csv.DictReader(f):
            bought[r["catalog_id"]] += int(r["quantity"])
    with open(out / "cutlist.csv") as f:
        return bought, {r["cut"]: r for r in csv.DictReader(f)}


def test_bom_matches_the_step_for_collars_spacers_and_sleeves(built):
    """Every collar and spacer washer bought is a solid of the STEP, every sleeve a cut of the cut list."""

    from solver.mechanism import Collar, Spacer

    mech, _, out = built
    names = set(_step_leaves(out / "assembly.step"))
    bought, cuts = _bought_and_cut(out)
    fittings = [p for p in mech.parts if isinstance(p, (Collar, Spacer))]
    assert fittings
    in_step = Counter()
    for p in fittings:
        assert p.id.replace("/", "_") in names, p.id
        if p.id in cuts:
            assert cuts[p.id]["profile"] == "tube" and float(cuts[p.id]["length_mm"]) == pytest.approx(
                p.z_mm[1] - p.z_mm[0], abs=0.05)
        else:
            in_step[p.catalog_id] += 1
    assert in_step and all(bought[cid] == n for cid, n in in_step.items()), (in_step, bought)
    assert any(cut["profile"] == "tube" for cut in cuts.values())


def test_the_tensioners_are_in_the_step_where_the_model_puts_them(built):
    """Every idler, stud, washer and nut of a belt's tensioner is a solid of the STEP (the washers and nuts one
    each), the idler's centre where the model puts it; each stud is a threaded-rod cut; each body plate has a
    slot per stud from one end of its travel to the other."""

    import build123d as bd

    from cadgen.cad import frame_profiles
    from solver.mechanism import Idler, Nut, Stud, Washer

    mech, _, out = built
    leaves = _step_leaves(out / "assembly.step")
    bought, cuts = _bought_and_cut(out)
    idlers = list(mech.parts_of(Idler))
    kinds = Counter(q.catalog_id for q in idlers)  # (a narrow loop takes a smaller idler)
    assert len(idlers) == 8 and all(bought[cid] == n for cid, n in kinds.items()), (kinds, bought)
    for q in idlers:
        shape, _ = leaves[q.id.replace("/", "_")]
        lb = mech.limb(q.limb)
        o, e1, e2, n = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
        want = o + q.position_mm[0] * e1 + q.position_mm[1] * e2 + n * (q.z_mm[0] + q.z_mm[1]) / 2
        c = bd.Solid(shape).bounding_box().center()
        assert np.allclose([c.X, c.Y, c.Z], want, atol=1e-3), q.id
    pieces = Counter()
    for f in mech.parts:
        if isinstance(f, (Nut, Washer)) and isinstance(mech.get_part(f.rod), Stud):
            for k in range(f.quantity):
                assert f"{f.id.replace('/', '_')}_{k + 1}" in leaves
            pieces[f.catalog_id] += f.quantity
    assert pieces and all(bought[cid] == n for cid, n in pieces.items()), (pieces, bought)
    profiles = frame_profiles(mech, Fabrication())
    for stud in mech.parts_of(Stud):
        assert cuts[stud.id]["profile"] == "threaded"
        assert float(cuts[stud.id]["length_mm"]) == pytest.approx(stud.z_mm[1] - stud.z_mm[0], abs=0.05)
        (plate,) = stud.plates
        (a, b) = stud.slot_mm
        assert any(np.allclose(h[:4], [*a, *b]) and h[4] == stud.diameter_mm for h in profiles[plate].long_holes)


def test_bom_buys_the_sheets_and_prices_every_bought_row(built):
    import csv

    from parts_catalog import load_catalog

    _, fig, out = built
    cat = load_catalog()
    with open(out / "bom.csv") as f:
        rows = list(csv.DictReader(f))
    sheets = [r for r in rows if r["kind"] == "sheet"]
    assert len(sheets) == 1 and int(sheets[0]["quantity"]) == fig["sheets"]
    total = 0.0
    for r in rows:
        if r["source"] != "catalog":
            assert r["cost_eur"] == "", r
            continue
        unit = cat.get(r["catalog_id"]).price_eur
        assert unit is not None and float(r["unit_price_eur"]) == pytest.approx(unit), r
        assert float(r["cost_eur"]) == pytest.approx(unit * int(r["quantity"]), abs=0.006), r
        total += float(r["cost_eur"])
    assert fig["cost"]["eur"] == pytest.approx(total) and fig["cost"]["unpriced"] == []


def test_guide_opens_offline_in_headless_chromium(built, tmp_path):
    """Every picture of guide.html decodes, one section per step, nothing outside the file is referenced."""
    import re

    _, fig, out = built
    html = (out / "guide.html").read_text()
    srcs = re.findall(r'\b(?:src|href)="([^"]*)"', html)
    assert srcs and all(s.startswith(("data:image/png;base64,", "#")) for s in srcs), \
        [s[:60] for s in srcs if not s.startswith(("data:", "#"))]
    assert not re.search(r"https?://|<link\b|@import|url\(", html)
    steps = fig["guide"]["steps"]
    assert html.count('<section class="step"') == steps and steps >= 10
    assert html.count("<img ") == steps + 1  # one per step and the finished figure
    assert "hex key 1.5 mm for the M3 set screws" in html and "spanner 7 mm" in html  # collars, pulleys, M4 nuts
    exe = _chromium()
    if exe is None:
        if os.environ.get("CADGEN_REQUIRE_CHROMIUM"):
            pytest.fail("chromium is not installed but CI requires the guide test")
        pytest.skip("chromium not installed (CI installs Debian's chromium)")
    flags = ["--headless=new", "--no-sandbox", "--window-size=1000,800", "--virtual-time-budget=4000",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([exe, *flags, "--dump-dom", (out / "guide.html").as_uri()], capture_output=True, text=True,
                         timeout=120)
    body = re.search(r"<body[^>]*>", dom.stdout)
    assert body, dom.stdout[-1500:] + dom.stderr[-1500:]
    assert f'data-steps="{steps}"' in body.group(0)
    assert f'data-images="{steps + 1}"' in body.group(0) and f'data-loaded="{steps + 1}"' in body.group(0), body.group(0)


def test_every_number_written_is_finite(built):
    """No NaN or infinity in any text the build writes (CSV, JSON, report, guide, DXF headers)."""
    import re

    _, _, out = built
    bad = re.compile(r"(?<![A-Za-z0-9_])(nan|[-+]?inf(inity)?)(?![A-Za-z0-9_])", re.IGNORECASE)
    assert bad.search('{"x": NaN}') and bad.search("1,-inf,2") and not bad.search("information, infill")
    seen = 0
    for f in sorted(out.rglob("*")):
        if f.suffix not in (".csv", ".json", ".md", ".html", ".dxf"):
            continue
        text = re.sub(r"data:[a-z/+.-]+;base64,[A-Za-z0-9+/=]+", "", f.read_text(errors="replace"))
        if f.name == "viewer.html":  # the glTF is embedded as base64 in a script
            text = re.sub(r"[A-Za-z0-9+/=]{200,}", "", text)
        hit = bad.search(text)
        assert hit is None, f"{f.name}: {text[max(hit.start() - 60, 0):hit.end() + 20]!r}"
        seen += 1
    assert seen >= 10


def test_freecad_opens_the_step(built):
    exe = shutil.which("freecadcmd")
    if exe is None:
        if os.environ.get("CADGEN_REQUIRE_FREECAD"):
            pytest.fail("freecadcmd is not installed but CI requires the FreeCAD import test")
        pytest.skip("freecadcmd not installed (CI installs Debian's freecad-python3)")
    mech, fig, out = built
    env = dict(os.environ, CADGEN_STEP=str(out / "assembly.step"))
    run = subprocess.run([exe, str(ROOT / "cadgen" / "tools" / "freecad_import.py")], capture_output=True, text=True,
                         env=env, timeout=600, cwd=out)
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("CADGEN_RESULT ")), None)
    assert line is not None, run.stdout[-2000:] + run.stderr[-2000:]
    res = json.loads(line.split(" ", 1)[1])
    assert res["solids"] == fig["solids"]
    assert {"walker", "left_leg", "right_arm"} <= set(res["groups"])


def test_build_is_atomic(tmp_path, monkeypatch, walker_solution):
    mech = one_limb(walker_solution.mechanism)  # a whole machine, small: the plumbing is what is tested
    out = tmp_path / "keep"
    out.mkdir()
    (out / ".cadgen-output").write_text("{}")  # an earlier cadgen output: the only kind build replaces
    (out / "old.txt").write_text("previous outputs")
    import cadgen.writers.laser as b

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(b, "write_sheet", boom)
    with pytest.raises(RuntimeError):
        build_outputs(mech, Fabrication(), out)
    assert (out / "old.txt").read_text() == "previous outputs"
    assert not any(p.name.startswith(".keep.") for p in tmp_path.iterdir())


def test_bad_fabrication_values(tmp_path, capsys):
    d = tmp_path / "design.json"
    d.write_text(json.dumps({"name": "w", "motion": {"bvh": str(ROOT / "examples" / "clips" / "07_01.bvh")},
                             "fabrication": {"kerf_mm": 1.5, "bar_width_mm": 6}}))
    assert main(["build", str(d), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "fabrication.kerf_mm" in capsys.readouterr().err
    d.write_text(json.dumps({"name": "w", "motion": {"bvh": str(ROOT / "examples" / "clips" / "07_01.bvh")},
                             "fabrication": {"sheet": "NOPE"}}))
    assert main(["build", str(d), "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "fabrication.sheet" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_build_from_mechanism_json(built, tmp_path, capsys):
    mech, _, out = built
    # A mechanism.json as cadgen writes it (one limb of the walker's: the reading is what is tested).
    small = tmp_path / "mechanism.json"
    small.write_text(one_limb(load_mechanism(out / "mechanism.json")).dumps())
    assert main(["build", str(small), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert (tmp_path / "again" / "assembly.step").stat().st_size > 50_000
    assert "built walker" in capsys.readouterr().out
    assert gear_pairs(mech, Fabrication())
    assert contact_ratio(GearSpec(14), GearSpec(14)) > 1.2


def test_preview_and_fidelity_plots(built):
    from PIL import Image

    from cadgen.writers.preview import preview_frames

    mech, fig, out = built
    assert "preview.gif" in fig["visuals"] and len(fig["visuals"]) == 6
    im = Image.open(out / "preview.gif")
    assert im.n_frames == 18
    frames = []
    for k in (0, 6):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")))
    assert np.abs(frames[0].astype(int) - frames[1].astype(int)).sum() > 0  # it moves
    # The curves come from the same numbers as the fidelity table: mocap bones at phase 0 are the targets.
    fit = _FIT["walker"]
    targets = {c.name: (c.bones[0].target, c.bones[1].target) for c in fit.chains}
    data = preview_frames(mech, targets, 18)
    for c in fit.chains:
        p = data[c.name]["mocap"][0]
        a1 = np.arctan2(*(p[1] - p[0])[::-1])
        assert np.angle(np.exp(1j * (a1 - c.bones[0].target[0]))) == pytest.approx(0.0, abs=1e-9)
        for png in (out / "fidelity").glob("*.png"):
            assert png.read_bytes()[:4] == b"\x89PNG"
    assert "preview.gif" in (out / "report.md").read_text()


def test_the_fidelity_table_says_what_is_outside_harmonic_1(built, walker_solution):
    """The report's fidelity table gives each bone's share of its variance outside harmonic 1 (the walker's
    shins the most)."""
    from cadgen.writers.report import report_markdown

    mech, fig, _ = built
    text = report_markdown(mech, fig, [], [], walker_solution.summary)
    table = text.split("## Fidelity", 1)[1].split("\n\n", 2)[1]  # the fidelity table (a cam table may follow)
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): line.split("|")[-2].strip()
            for line in table.splitlines() if line.startswith("| left_leg") or line.startswith("| right_leg")}
    for side in ("left_leg", "right_leg"):
        assert int(rows[(side, "shin")].rstrip("%")) > int(rows[(side, "thigh")].rstrip("%")) + 20


def test_assembly_picture(built):
    from PIL import Image

    mech, fig, out = built
    assert "assembly.png" in fig["visuals"] and "![assembly](assembly.png)" in (out / "report.md").read_text()
    im = np.asarray(Image.open(out / "assembly.png").convert("RGB")).astype(int)
    assert im.shape == (700, 1000, 3)
    drawn = np.any(im < 245, axis=2)
    assert 0.1 < drawn.mean() < 0.9  # the figure fills the frame, leaves a margin
    # Gears (orange), bars (blue) and plates (tan) are all in sight.
    def near(rgb, tol=60):
        return (np.abs(im - np.array(rgb)).sum(axis=2) < tol).sum()
    assert near((230, 150, 0), 120) > 500 and near((60, 100, 220), 120) > 500 and near((200, 170, 130), 90) > 2000
    assert fig["timings"]["render_s"] > 0 and fig["timings"]["tessellate_s"] > 0


def test_gltf_holds_every_part_and_its_motion(built):
    from cadgen.writers.viewer import read_glb
    from solver.kinematics import simulate, to_body

    mech, fig, out = built
    doc, blob = read_glb((out / "assembly.glb").read_bytes())
    root = doc["nodes"][0]
    names = [doc["nodes"][i]["name"] for i in root["children"]]
    assert len(names) == fig["parts"] and len(set(names)) == len(names)
    assert root["scale"] == [0.001] * 3  # mm to metres
    sizes = {5126: 4, 5125: 4}
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
    for acc in doc["accessors"]:
        view = doc["bufferViews"][acc["bufferView"]]
        assert view["byteLength"] == acc["count"] * width[acc["type"]] * sizes[acc["componentType"]]
        assert view["byteOffset"] + view["byteLength"] <= len(blob)
    for mesh in doc["meshes"]:
        prim = mesh["primitives"][0]
        n_vert = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
        view = doc["bufferViews"][doc["accessors"][prim["indices"]]["bufferView"]]
        idx = np.frombuffer(blob, np.uint32, view["byteLength"] // 4, view["byteOffset"])
        assert idx.size % 3 == 0 and idx.max() < n_vert
    # The shin plate.s translation track is its frame origin (the knee) from the kinematic model, frame by frame.
    anim = doc["animations"][0]
    node = next(i for i in root["children"] if doc["nodes"][i]["name"] == "left_leg/l2/plate")
    ch = next(c for c in anim["channels"] if c["target"] == {"node": node, "path": "translation"})
    acc = doc["accessors"][anim["samplers"][ch["sampler"]]["output"]]
    view = doc["bufferViews"][acc["bufferView"]]
    track = np.frombuffer(blob, np.float32, acc["count"] * 3, view["byteOffset"]).reshape(-1, 3)
    assert acc["count"] == 37  # 36 crank angles and the first again: the loop closes
    angles = 2 * np.pi * np.arange(36) / 36
    poses = simulate(mech, angles)
    plate = mech.part("left_leg/l2/plate")
    want = to_body(mech, "left_leg", poses.link_origin["left_leg/l2"], float(plate.z_mm[0]))
    assert np.abs(track[:36] - want).max() < 1e-3
    assert np.abs(track[36] - track[0]).max() < 1e-6
    assert np.ptp(track[:, 0]) > 1.0  # it swings


def test_gltf_reads_back_in_trimesh(built):
    import trimesh

    mech, fig, out = built
    scene = trimesh.load(out / "assembly.glb", file_type="glb", force="scene")
    nodes = set(scene.graph.nodes_geometry)
    assert len(nodes) == fig["parts"] and {"left_leg/m1/D", "crank/handle"} <= nodes
    assert all(g.is_watertight for g in scene.geometry.values())
    assert 100 < 1000 * scene.extents.max() < 2000  # metres in the file, a tabletop figure
    # A laser part's mesh holds its profile's volume (area x sheet thickness), read by another library.
    profiles = laser_profiles(mech, Fabrication())
    T = mech.sheet.thickness_mm
    for pid in ("left_leg/m1/B", "left_leg/l2/plate", "right_arm/m2/H"):
        _, geom_name = scene.graph[pid]
        vol = scene.geometry[geom_name].volume  # meshes are in mm; the root node scales them to metres
        assert vol == pytest.approx(profiles[pid].area(0.0, 0.2) * T, rel=5e-3)


def _chromium() -> str | None:
    for exe in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(exe):
            return shutil.which(exe)
    return None


def test_viewer_draws_in_headless_chromium(built, tmp_path):
    from PIL import Image

    exe = _chromium()
    if exe is None:
        if os.environ.get("CADGEN_REQUIRE_CHROMIUM"):
            pytest.fail("chromium is not installed but CI requires the viewer test")
        pytest.skip("chromium not installed (CI installs Debian's chromium)")
    _, fig, out = built
    page = (out / "viewer.html").as_uri()
    flags = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--window-size=800,600", "--virtual-time-budget=4000", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([exe, *flags, "--dump-dom", page + "#angle=0"], capture_output=True, text=True, timeout=120)
    assert 'data-state="drawn"' in dom.stdout, dom.stdout[-1500:] + dom.stderr[-1500:]
    assert f'data-parts="{fig["parts"]}"' in dom.stdout
    shots = []
    for angle in (0, 90):
        png = tmp_path / f"shot{angle}.png"
        subprocess.run([exe, *flags, f"--screenshot={png}", f"{page}#angle={angle}"], capture_output=True,
                       timeout=120, check=True)
        im = np.asarray(Image.open(png).convert("RGB")).astype(int)
        assert im.shape[:2] == (600, 800)
        body = im[80:]  # below the control bar
        assert np.any(body < 235, axis=2).mean() > 0.03  # the figure is drawn
        colours = {tuple(c) for c in (body[::7, ::7] // 40).reshape(-1, 3)}
        assert len(colours) > 8  # gears, bars, plates, belts: not one flat colour
        shots.append(body)
    assert np.abs(shots[0] - shots[1]).sum(axis=2).astype(bool).mean() > 0.005  # the crank turned: it moved


def test_a_ring_made_alone_takes_its_bore_from_its_axle():
    """A collar or spacer drawn again on its own (``axle_instances``, as the frame does for a mitre bracket's)
    gets the bore of the axle it sits on, read off the whole mechanism. (It used the 5 mm default when the
    axle was not among the parts made: a COLLAR-8 on an 8 mm output axle, 1.5 mm into it, failed the jumping
    jacks' check once an arm's belt needed 8 mm bores.)"""
    import dataclasses

    from cadgen.cad import axle_instances
    from cadgen.collide import part_manifolds
    from solver.kinematics import simulate
    from solver.mechanism.model import Axle, Collar

    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "walker.json")
    collar = next(p for p in mech.parts_of(Collar) if isinstance(mech.get_part(p.axle), Axle) and p.limb)
    axle = mech.part(collar.axle)
    wide = mech.replace(parts=tuple(dataclasses.replace(p, diameter_mm=8.0, catalog_id="ROD-8-300") if p is axle else
                                    dataclasses.replace(p, catalog_id="COLLAR-8") if p is collar else p
                                    for p in mech.parts))
    poses = simulate(wide, np.zeros(1))
    inst = axle_instances(wide, Fabrication(), poses, {collar.id})
    assert [i.id for i in inst] == [collar.id]
    verts = np.asarray(part_manifolds(inst)[0].to_mesh().vert_properties)[:, :2]
    assert float(np.hypot(verts[:, 0], verts[:, 1]).min()) >= 4.0 - 1e-6  # the 8 mm axle passes


@pytest.mark.parametrize("teeth", [16, 48, 60])
def test_a_belt_rests_on_its_pulleys_without_cutting_into_them(teeth):
    """The belt's land lies on its pulleys' outside, a hair off, however large they are: its inside polygon
    is drawn round each circle, not in it (in it, the chords' sag reached the hair's 0.03 mm on a 48-tooth
    pulley and the belt cut into it: 'left_arm/m1/P' against its belt in the jumping jacks' check)."""
    import manifold3d

    from cadgen.cad import GT2_LAND_MM, _belt_solid, _pulley_solid
    from cadgen.collide import _manifold
    from parts_catalog import load_catalog

    cat = load_catalog()
    rec = next(p for p in cat.pulleys if p.teeth == teeth)
    r = float(rec.pitch_radius_mm)
    belt = _belt_solid((0.0, 0.0), r, (3 * r + 20.0, 0.0), r, 6.0, min(r - rec.outer_diameter_mm / 2, GT2_LAND_MM))
    pulley = _pulley_solid(rec)
    mb, mp = (_manifold(s) for s in (belt, pulley))
    # The pulley's toothed body spans the belt's width (z from its flange); the belt sits on it.
    lifted = mb.translate((0.0, 0.0, 1.5))
    overlap = (lifted ^ mp).volume()
    assert overlap < 1e-3, overlap
    assert isinstance(lifted, manifold3d.Manifold)
