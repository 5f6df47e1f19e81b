"""Joint motion and layout optimisation (solver/mechanism/codesign.py): the layout's link floors, the shortest
link a cam needs, the rounds on a clip where a cam had no room (a walker variant), the objective deciding,
and nothing changed where there is nothing to try (the walker)."""

from __future__ import annotations

import dataclasses

import pytest
from conftest import ROOT

from solver.cam import PARTS_ADDED
from solver.layout import LayoutSettings, solve_layout
from solver.mechanism.build import cam_link_floor, choose_cams
from solver.mechanism.codesign import CodesignStatus, codesign, objective


@pytest.fixture(scope="module")
def big_stride(tmp_path_factory):
    """07_01 (the walker) with the left hip's swing 1.5 times as wide, fitted with the first bar-ratio weight
    (1e-4): the layout's left thigh is too short for a cam on its shin (at the default 3e-5 the fit's proportions
    make it long enough at once, and the joint optimisation has nothing to do)."""
    import sys

    sys.path.insert(0, str(ROOT / "tests"))
    from variants import amplitude, write_variant

    from cadgen.api import solve

    clip = ROOT / "examples" / "clips" / "07_01.bvh"
    design = write_variant(clip, amplitude("LeftUpLeg", 1.5), tmp_path_factory.mktemp("big_stride"),
                           {"codesign": "auto", "bar_ratio_weight": 1e-4})
    return solve(design, fit_workers=1)


def test_the_walker_is_the_sequential_design_and_its_objective_is_the_sum_of_its_terms(walker_solution):
    # fit.codesign is auto by default. Its shins' cams have room; its left thigh's four-bar leaves 4.1 deg, so
    # a cam on the body plate is tried with gear D_1 further out, and not kept: the sequential design is built.
    co = walker_solution.codesign
    assert co.status is CodesignStatus.UNCHANGED and co.chosen is co.rounds[0]
    assert all(not r.kept and r.objective >= co.rounds[0].objective for r in co.rounds[1:])
    r = co.rounds[0]
    moving = [walker_solution.final[c.name][b.name] for c in walker_solution.fit.chains for b in c.bones
              if b.module is not None]
    assert r.parts_added == PARTS_ADDED * len(r.cams) == 2 * PARTS_ADDED
    assert r.rms_sum_deg == pytest.approx(sum(moving))
    assert r.layout_energy == pytest.approx(walker_solution.layout.objective)
    assert r.objective == pytest.approx(r.layout_energy + co.motion_weight * (sum(moving) + r.parts_added / 2.0))
    assert co.gain == 0.0


def test_the_objective_counts_parts_only_when_added_and_refuses_them_at_no_worth():
    assert objective(10.0, 3.0, 0, 5.0, 0.0) == pytest.approx(25.0)
    assert objective(10.0, 3.0, 7, 5.0, 2.0) == pytest.approx(10.0 + 5.0 * (3.0 + 3.5))
    assert objective(10.0, 3.0, 7, 5.0, 0.0) == float("inf")


def test_a_link_floor_makes_the_layout_lengthen_that_link(walker_solution):
    a, fit = walker_solution.analysis, walker_solution.fit
    base = solve_layout(a, fit)
    link = base.limb("left_leg").link_mm[0]
    floored = solve_layout(a, fit, LayoutSettings(link_floor_mm=(("left_leg", link + 12.0),)))
    assert floored.limb("left_leg").link_mm[0] >= link + 12.0 - 1e-6
    # A floor costs the layout: its energy is higher than without.
    assert floored.objective > base.objective


def test_the_shortest_link_for_a_cam_takes_one_and_the_layouts_link_did_not(big_stride):
    sol = big_stride
    first = sol.codesign.rounds[0]
    assert "left_leg/shin" not in first.cams
    base = solve_layout(sol.analysis, sol.fit, sol.design.layout)
    chosen = choose_cams(sol.fit, base, sol.design.layout, "auto")
    assert not chosen[("left_leg", "shin")].chosen and "no cam module fits" in chosen[("left_leg", "shin")].reason
    floor = cam_link_floor(sol.fit, base, "left_leg", sol.design.layout)
    assert floor is not None and floor > base.limb("left_leg").link_mm[0]
    again = choose_cams(sol.fit, solve_layout(sol.analysis, sol.fit, dataclasses.replace(
        sol.design.layout, link_floor_mm=(("left_leg", floor + 0.05),))), sol.design.layout, "auto")
    assert again[("left_leg", "shin")].chosen


def test_a_round_that_lowers_the_objective_is_built(big_stride):
    sol = big_stride
    co = sol.codesign
    assert co.status is CodesignStatus.IMPROVED and co.gain > 0
    first, kept = co.rounds[0], co.chosen
    assert kept.index >= 1 and "left_leg/shin" in kept.cams and kept.objective < first.objective
    assert kept.rms_sum_deg < first.rms_sum_deg and kept.median_deg <= first.median_deg
    # What is built is the kept round's design: its floor met, its cams in the mechanism, its fidelity reported.
    floor = dict(kept.link_floor_mm)["left_leg"]
    assert sol.layout.limb("left_leg").link_mm[0] >= floor - 0.01
    assert "shin" in (sol.mechanism.limb("left_leg").cams or {})
    assert sol.summary["summary"]["final_median_rms_deg"] == pytest.approx(kept.median_deg)
    assert sol.summary["codesign"]["rounds"][kept.index]["kept"] is True


def test_a_round_the_objective_does_not_favour_is_not_built(big_stride):
    """Planted: with a degree worth almost nothing, the same longer link is tried and refused."""
    sol = big_stride
    co = codesign(sol.design.name, sol.analysis, sol.fit, sol.design.layout, sol.design.fabrication.sheet,
                  motion_weight=0.01)
    assert co.status is CodesignStatus.UNCHANGED and len(co.rounds) == 2
    assert not co.rounds[1].kept and co.rounds[1].objective >= co.rounds[0].objective
    assert co.chosen is co.rounds[0] and "left_leg/shin" not in co.rounds[0].cams
    assert co.layout.limb("left_leg").link_mm[0] < dict(co.rounds[1].link_floor_mm)["left_leg"]


def test_codesign_off_runs_the_sequential_design_only(big_stride):
    sol = big_stride
    co = codesign(sol.design.name, sol.analysis, sol.fit, sol.design.layout, sol.design.fabrication.sheet, rounds=0)
    assert co.status is CodesignStatus.OFF and len(co.rounds) == 1
    assert co.rounds[0].objective == pytest.approx(sol.codesign.rounds[0].objective)


def test_a_cam_is_mounted_where_its_swing_matches_on_average(tmp_path):
    """09_01 with a still second first: its right shin's cam once ran 2.9 deg (mean) off its plan as built (then
    floored for room), because the shin was mounted at the target's start angle and the series' error there
    shifted the whole swing. Mounted where the swing matches on average, the mean error as built is nil. (Its
    cam is now planned through a gear A twice D's size without a floor, and there the old mount is 0.01 deg off
    the new: so a mount 2 deg off is what is planted, and seen.)"""
    import sys

    import numpy as np

    sys.path.insert(0, str(ROOT / "tests"))
    from variants import idle_start, write_variant

    from cadgen.api import solve
    from solver.kinematics import simulate
    from solver.mechanism import Mount

    design = write_variant(ROOT / "examples" / "clips" / "09_01.bvh", idle_start(1.0), tmp_path, {"codesign": "auto"})
    sol = solve(design, fit_workers=1)
    assert "right_leg/shin" in sol.codesign.chosen.cams
    bone = sol.fit.chain("right_leg").bones[1]

    def mean_error_deg(mech) -> float:
        crank = 2 * np.pi * np.arange(sol.fit.samples + 1) / sol.fit.samples
        p = simulate(mech, crank)
        model = p.link_angle["right_leg/l2"] - p.link_angle["right_leg/l1"]
        return float(np.degrees(np.mean(np.angle(np.exp(1j * (bone.target - model)))[:-1])))

    assert abs(mean_error_deg(sol.mechanism)) < 0.2
    mount = next(j for j in sol.mechanism.joints_of(Mount) if j.child == "right_leg/l2")
    planted = sol.mechanism.replace(joints=tuple(dataclasses.replace(j, offset_rad=j.offset_rad + np.radians(2.0))
                                                 if j is mount else j for j in sol.mechanism.joints))
    assert abs(mean_error_deg(planted)) == pytest.approx(2.0, abs=0.2)
