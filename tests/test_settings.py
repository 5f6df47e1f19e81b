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
