"""One owner per setting: the design's fabrication sheet reaches the mechanism, the STEP, the BOM and the nesting."""

from __future__ import annotations

import csv
import json

from conftest import synthetic_walker

from cadgen.cli import main


def test_non_default_sheet_sets_thickness_everywhere(tmp_path):
    clip = tmp_path / "walk.bvh"
    clip.write_text(synthetic_walker(fps=30.0, cycles=3.0))
    design = tmp_path / "design.json"
    design.write_text(json.dumps({"name": "thick", "motion": {"bvh": str(clip)},
                                  "fabrication": {"sheet": "PLY-4-600x400"}}))
    out = tmp_path / "out"
    assert main(["build", str(design), "--out", str(out), "--quiet", "--check-samples", "0"]) == 0
    mech = json.loads((out / "mechanism.json").read_text())
    assert mech["sheet"] == {"catalog_id": "PLY-4-600x400", "material": "birch_plywood", "thickness_mm": 4.0}
    laser = [p for p in mech["parts"] if p["source"] == "laser" and "thickness_mm" in p]
    assert laser and all(p["thickness_mm"] == 4.0 for p in laser)
    assert all(abs(p["z_mm"][1] - p["z_mm"][0] - 4.0) < 1e-9 for p in laser if "z_mm" in p)
    with open(out / "bom.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["source"] == "laser"]
    assert rows and {r["catalog_id"] for r in rows} == {"PLY-4-600x400"} and {r["thickness_mm"] for r in rows} == {"4.0"}
    # The STEP: every laser part's solid is 4 mm thick (the limb planes are world-axis aligned, so its thinnest
    # bounding-box side is its thickness), none 3 mm.
    import build123d as bd

    # (Pins, 3 mm across, are thin in two directions: not sheets.)
    sizes = [sorted(s.bounding_box().size) for s in bd.import_step(str(out / "assembly.step")).solids()]
    mins = [round(s[0], 2) for s in sizes if s[1] > 3.5]
    assert mins.count(4.0) >= len(laser) and 3.0 not in mins
    assert "PLY-4-600x400 (birch_plywood, 4 mm)" in (out / "report.md").read_text()


def test_the_clearance_setting_is_kept_from_layout_to_check(tmp_path):
    """``layout.clearance_mm`` is one setting: the layout, the retention, the tensioners and the frame keep it
    and the check asks it. With 2 mm spacer washers (the layers' gap along an axle) and 2 mm asked, the walker
    keeps 2 mm between every pair in relative motion (1 mm as shipped); asked of 1 mm washers it is refused
    before the fit, naming the field and line."""
    import shutil

    import pytest
    from conftest import ROOT

    from cadgen.api import check
    from cadgen.design import load_design
    from cadgen_base.errors import DesignError

    cat = tmp_path / "catalog"
    shutil.copytree(ROOT / "parts_catalog", cat, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    rows = (cat / "fasteners.csv").read_text().splitlines()
    (cat / "fasteners.csv").write_text("\n".join(
        ",".join(f[:3] + ["2"] + f[4:]) if f[1:2] == ["spacer_washer"] else r
        for r, f in ((r, r.split(",")) for r in rows)) + "\n")
    clip = str(ROOT / "examples" / "clips" / "07_01.bvh")
    design = tmp_path / "design.json"
    design.write_text(json.dumps({"name": "roomy", "motion": {"bvh": clip}, "layout": {"clearance_mm": 2.0},
                                  "fabrication": {"catalog": str(cat)}}))
    res = check(design, samples=24, out=tmp_path / "out")
    rep = res.report
    assert res.mechanism.layout.clearance_mm == 2.0 and rep.clearance_mm == 2.0
    assert rep.ok, rep.state
    assert rep.min_clearance_mm >= 2.0 - 0.02 and rep.closest_axial["clearance_mm"] >= 0.5 - 0.02
    # The same mechanism asked a little more fails on the pairs the layout placed at exactly 2 mm (at 4 angles).
    from cadgen.collide import check_collisions

    assert not check_collisions(res.mechanism, load_design(design).fabrication, 4, min_clearance_mm=2.5).ok
    tight = tmp_path / "tight.json"
    tight.write_text(json.dumps({"name": "tight", "motion": {"bvh": clip}, "layout": {"clearance_mm": 2.0}}))
    with pytest.raises(DesignError) as err:
        load_design(tight)
    assert err.value.field == "layout.clearance_mm" and "1 mm spacer washers" in str(err.value)
    assert main(["build", str(tight), "--quiet"]) == 2
