"""The public Python API: a design solved, built and checked in a few lines, as the README shows."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT, one_limb, synthetic_walker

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


def test_an_invalid_solid_fails_the_build_and_keeps_the_old_output(tmp_path, monkeypatch):
    """A planted invalid solid (a solid of one open face) fails the build with a one-line error naming the
    part (its mesh is found open before BRepCheck sees it: this was a traceback), and the folder keeps what it
    held."""
    import dataclasses

    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid
    from OCP.TopoDS import TopoDS

    import cadgen.cad

    from cadgen.mechfile import load_mechanism

    # A whole machine, small (the stored walker's left leg and the crank): the build's plumbing is what is tested.
    mech = one_limb(load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "walker.json"))
    out = tmp_path / "out"
    res = cadgen.build(mech, out=out, check_samples=0)
    before = (out / "assembly.step").read_bytes()
    open_face = bd.Solid(BRepBuilderAPI_MakeSolid(TopoDS.Shell_s(bd.Shell([bd.Face.make_rect(9, 9)]).wrapped)).Solid())
    assert not open_face.is_valid
    real = cadgen.cad.part_instances
    victim = next(p.id for p in mech.parts if p.id.endswith("/m1/B"))

    def planted(*args, **kwargs):
        return [dataclasses.replace(i, solid=open_face) if i.id == victim else i for i in real(*args, **kwargs)]

    monkeypatch.setattr(cadgen.cad, "part_instances", planted)
    with pytest.raises(CadgenError, match=f"invalid solids: {victim}"):
        cadgen.build(mech, out=out, check_samples=0)
    assert (out / "assembly.step").read_bytes() == before and res.ok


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
