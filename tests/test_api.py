"""The public Python API: a design solved, built and checked in a few lines, as the README shows."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT, synthetic_walker

import cadgen
from cadgen_base.errors import CadgenError


def test_script_a_build(tmp_path):
    clip = tmp_path / "walk.bvh"
    clip.write_text(synthetic_walker(fps=30.0, cycles=3.0))
    (tmp_path / "design.json").write_text(json.dumps({"name": "scripted", "motion": {"bvh": "walk.bvh"}}))

    sol = cadgen.solve(tmp_path / "design.json")
    assert sol.ok and sol.mechanism.name == "scripted" and sol.summary["summary"]["modules"] > 0
    res = cadgen.build(sol, out=tmp_path / "out", check_samples=0)
    assert res.out_dir == tmp_path / "out" and (res.out_dir / "assembly.step").is_file()
    assert res.figures["parts"] > 50 and res.ok
    assembly = res.assembly()
    assert len(assembly.solids()) == res.figures["solids"]
    chk = cadgen.check(res.out_dir, samples=8)
    assert chk.out_dir == res.out_dir and (res.out_dir / "collision.json").is_file()
    assert chk.report.samples == 8 and chk.ok == chk.report.ok


def test_api_refuses_bad_options_before_work(tmp_path):
    with pytest.raises(CadgenError, match="--check-samples"):
        cadgen.build(ROOT / "examples" / "walker" / "design.json", out=tmp_path / "o", check_samples=-1)
    with pytest.raises(CadgenError, match="--samples"):
        cadgen.check(ROOT / "tests" / "data" / "mechanisms" / "walker.json", samples=0)
    assert not (tmp_path / "o").exists()


def test_import_cadgen_is_light():
    """``import cadgen`` loads no CAD package; the API is imported on first use."""
    code = "import sys, cadgen; assert 'build123d' not in sys.modules and 'OCP' not in sys.modules; cadgen.solve"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
