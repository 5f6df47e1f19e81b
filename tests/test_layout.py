"""Layout MIP and mechanism: bounds, stock parts, belts, determinism, infeasibility messages."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from conftest import clip_path

from parts_catalog import DEFAULT_DIR, load_catalog
from solver.analysis import analyze
from solver.bvh import read_bvh
from cadgen_base.errors import InfeasibleDesignError
from solver.kinematics import to_body
from solver.layout import LayoutSettings, LayoutStatus, belt_length, center_for_length, solve_layout
from solver.mechanism import (
    Belt, CouplerBar, CrankBar, LaserPart, Mechanism, Pulley, RockerBar, SpurGear, StockPart, build_mechanism, dumps,
    final_fidelity)
from solver.motion import fit_motion

CAT = load_catalog()


@pytest.fixture(scope="module")
def walker(walker_solution):
    # The example's design is the whole clip with default settings: its solve is this test's walker.
    a, fit, lay = walker_solution.analysis, walker_solution.fit, walker_solution.layout
    return a, fit, lay, build_mechanism("walker", a, fit, lay)


@pytest.fixture(scope="module")
def walker_cc():
    a = analyze(read_bvh(clip_path("002_01")))
    return a, fit_motion(a)


def test_belt_length_formula():
    # Equal pulleys: two straight spans and one full circumference.
    assert belt_length(50.0, 5.0, 5.0) == pytest.approx(100 + 2 * math.pi * 5)
    for r1, r2, length in ((5.0, 10.0, 200.0), (15.28, 5.09, 122.0), (9.5, 9.5, 100.0)):
        c = center_for_length(length, r1, r2)
        assert belt_length(c, r1, r2) == pytest.approx(length, abs=1e-9)
    assert center_for_length(10.0, 10.0, 10.0) is None  # shorter than the pulleys themselves


def test_layout_respects_every_bound(walker):
    a, fit, lay, mech = walker
    s = LayoutSettings()
    assert lay.status is LayoutStatus.OPTIMAL
    assert lay.variables > 0 and lay.binaries > 0 and lay.constraints > 0
    for limb in lay.limbs:
        cf = fit.chain(limb.name)
        for m in limb.modules:
            assert s.min_teeth <= m.teeth <= s.max_teeth
            assert min(m.bars_mm) >= s.min_bar_mm - 1e-6
            assert m.gear_center_mm == pytest.approx(m.teeth * s.gear_module_mm)
            # The four-bar keeps the fitted ratios.
            mod = next(b.module for b in cf.bones if b.name == m.bone)
            assert m.crank_mm / m.ground_mm == pytest.approx(mod.b / mod.g)
            assert m.coupler_mm / m.ground_mm == pytest.approx(mod.h / mod.g)
        if len(limb.modules) == 2:
            # D, A and J collinear along link 1.
            m2 = limb.modules[1]
            assert limb.link_mm[0] == pytest.approx(m2.gear_center_mm + m2.ground_mm, abs=1e-6)
            q = limb.chain_belt
            assert q is not None and 0 <= q.slack_teeth <= s.max_slack_teeth + 1e-9
            ratio = abs(limb.modules[1].turns / limb.modules[0].turns)
            assert q.driver_teeth / q.driven_teeth == pytest.approx(ratio)
            m1 = limb.modules[0]
            assert q.center_mm == pytest.approx(m1.gear_center_mm + m1.ground_mm, abs=1e-6)
        d = limb.drive
        assert d is not None and 0 <= d.slack_teeth <= s.max_slack_teeth + 1e-9
        assert d.driver_teeth / d.driven_teeth == pytest.approx(abs(limb.modules[0].turns))


def test_every_part_is_stock_or_laser_cut(walker):
    *_, mech = walker
    ids = {p.id for t in (CAT.pulleys, CAT.belts, CAT.bevel_gears, CAT.axles, CAT.collars, CAT.fasteners, CAT.idlers)
           for p in t}
    assert mech.parts
    for p in mech.parts:
        assert isinstance(p, (LaserPart, StockPart)) and p.source in ("laser", "catalog"), p.id
        if isinstance(p, StockPart):
            assert p.catalog_id in ids, p
        if isinstance(p, (CrankBar, RockerBar, CouplerBar)):
            assert p.length_mm >= 8.0 - 0.01
        if isinstance(p, SpurGear):
            assert 14 <= p.teeth <= 80
        if isinstance(p, Belt):
            # As cut (bars to 0.01 mm) a belt may be a hundredth of a tooth tight, never slack beyond a tooth.
            assert -0.01 <= p.slack_teeth <= 1.0 + 1e-9, p


def test_pulleys_fit_their_axles(walker):
    *_, mech = walker
    for p in mech.parts_of(Pulley):
        assert CAT.get(p.catalog_id).bore_mm == mech.part(p.axle).diameter_mm


def test_drive_belt_span_is_the_crank_distance(walker):
    *_, mech = walker
    crank = np.array(mech.crank.position_mm)
    for limb in mech.limbs:
        pulley = mech.part(f"{limb.name}/drive/pulley")
        belt = mech.part(f"{limb.name}/drive/belt")
        pos = to_body(mech, limb.name, np.array(pulley.position_mm))
        trace = np.array([crank[0], limb.origin_mm[1], crank[2]])  # sagittal limbs
        assert np.linalg.norm(pos - trace) == pytest.approx(belt.center_mm, abs=1e-6)


def test_mechanism_is_deterministic_json(walker):
    a, fit, lay, mech = walker
    again = build_mechanism("walker", a, fit, solve_layout(a, fit))
    assert dumps(mech) == dumps(again)
    doc = json.loads(dumps(mech))
    assert doc["schema"] == "cadgen.mechanism" and doc["version"] == 1


def test_final_fidelity_is_within_a_degree_of_the_fit(walker):
    a, fit, lay, mech = walker
    final = final_fidelity(Mechanism.from_json(json.loads(dumps(mech))), fit)
    for cf in fit.chains:
        for b in cf.bones:
            assert abs(final[cf.name][b.name] - b.rms_deg) < 1.0


def test_missing_pulley_ratio_names_the_ratio_and_the_closest(walker_cc, tmp_path):
    a, fit = walker_cc
    turns = [(c.name, [b.module.turns for b in c.bones if b.module]) for c in fit.chains]
    assert any(len(t) == 2 and abs(t[1] / t[0]) == 2 for _, t in turns), turns  # the CC walk's shins need 2:1
    folder = tmp_path / "cat"
    shutil.copytree(DEFAULT_DIR, folder, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    rows = (folder / "pulleys_gt2.csv").read_text().splitlines()
    keep = [rows[0]] + [r for r in rows[1:] if r.split(",")[1] in ("16", "20", "24")]
    (folder / "pulleys_gt2.csv").write_text("\n".join(keep) + "\n")
    with pytest.raises(InfeasibleDesignError) as info:
        solve_layout(a, fit, LayoutSettings(catalog=str(folder)))
    msg = str(info.value)
    assert "pulley ratio 2:1" in msg and "closest is 24:16 = 1.500" in msg


def test_impossible_bound_is_named(walker):
    a, fit, *_ = walker
    with pytest.raises(InfeasibleDesignError) as info:
        solve_layout(a, fit, LayoutSettings(max_scale_mm=1.0))
    assert "largest linkage scale" in str(info.value)


@pytest.mark.parametrize("name", ["walker", "walker_cc", "runner", "jumping_jacks"])
def test_every_module_keeps_1mm_round_its_pivot_as_cut(name):
    """Gear A's teeth, the crank's tip and the coupler keep 1 mm from pivot J's sleeve (it spans their layers),
    counting the bosses the CAD layer grows round the bars' pin holes. The runner's gear A once passed 0.85 mm
    from it (the bare axle was counted, not the sleeve) and the bars' ends were taken as half their width."""
    from solver.fourbar import coupler_pivot_clearance

    from cadgen.fabrication import Fabrication
    from cadgen.mechfile import load_mechanism

    from conftest import ROOT

    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / f"{name}.json")
    s, fab = LayoutSettings(), Fabrication()
    sleeve = max(s.axle_radius_mm, s.pivot_radius_mm)
    end = fab.bar_end_radius_mm
    assert end > fab.bar_width_mm / 2  # the default pin hole needs a boss: the case this test is about
    for j in mech.joints:
        if j.kind != "fourbar":
            continue
        b, c, g, h = j.bars_mm
        gear = mech.part(j.parent.rsplit("/", 1)[0] + "/A")
        tip = gear.pitch_radius_mm + gear.module_mm
        assert g - tip - sleeve >= 1.0 - 0.02, (j.child, g - tip - sleeve)  # bars cut to 0.01 mm
        assert (g - b) - end - sleeve >= 1.0 - 0.02, j.child
        assert coupler_pivot_clearance(b, c, g, h, j.branch) - end - s.pivot_radius_mm >= 1.0 - 0.02, j.child


def test_a_reduction_belts_smaller_pulley_keeps_teeth_for_its_idler():
    """Teeth in mesh on a belt's smaller pulley, and the margin the layout keeps for the tensioner's push: 16
    teeth wrap 8 at 1 : 1, 32 : 16 on 42.7 mm leave 7.4 (too few for an idler to push in and keep 6), 40 : 20 on
    the same span 9.1."""
    from solver.layout import IDLER_PUSH_TEETH, MIN_TEETH_IN_MESH, _combos, teeth_in_mesh, tension_margin_teeth

    r16, r20, r32, r40 = (t * 2.0 / (2 * math.pi) for t in (16, 20, 32, 40))
    assert teeth_in_mesh(16, r16, r16, 50.0) == pytest.approx(8.0)
    assert teeth_in_mesh(16, r16, r32, 42.7) == pytest.approx(7.40, abs=0.01)
    assert teeth_in_mesh(32, r32, r16, 42.7) + 2 * teeth_in_mesh(16, r16, r32, 42.7) == pytest.approx(32.0)
    assert teeth_in_mesh(20, r20, r40, 42.7) == pytest.approx(9.05, abs=0.01)
    s = LayoutSettings()
    two = _combos(CAT, 2.0, s, 300.0, driver_bore=5.0)
    small = {c.driven.teeth: tension_margin_teeth(c) for c in two if 40 < c.lo < 46}
    assert small[16] < 0 <= small[20]
    assert small[20] == pytest.approx(9.05 - MIN_TEETH_IN_MESH - IDLER_PUSH_TEETH, abs=0.1)
    # A 16-tooth pair at 1 : 1 (the walker's belts up its thighs and upper arms) keeps its room.
    assert all(tension_margin_teeth(c) >= -1e-9 for c in _combos(CAT, 1.0, s, 300.0) if c.driven.teeth == 16)


def test_pulleys_that_differ_only_in_bore_are_both_kept_for_a_bore_that_must_match():
    """The 40-tooth pulley comes with 5 and 8 mm bores. Pruned before the bore is asked for, one of the two
    twins stands for both, and a P_1 that must have the crank shaft's 5 mm bore lost the 40 : 20 pair; filtered
    first, it has it."""
    from solver.layout import _combos

    s = LayoutSettings()
    pruned = [c for c in _combos(CAT, 2.0, s, 300.0) if c.driver.teeth == 40]
    assert pruned and {c.driver.bore_mm for c in pruned} == {8.0}  # the twin listed first stands for both
    kept = [c for c in _combos(CAT, 2.0, s, 300.0, driver_bore=5.0) if c.driver.teeth == 40]
    assert kept and {c.driver.bore_mm for c in kept} == {5.0}
    assert {c.driven.bore_mm for c in _combos(CAT, 2.0, s, 300.0, max_driven_bore=5.0)} == {5.0}
