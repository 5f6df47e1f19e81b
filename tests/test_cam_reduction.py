"""A knee cam driven through gear A twice gear D's size (issue 14, the clips the examples never showed).

A cam turns once per cycle relative to its link, and its link's swing is part of that turn: gear A rolls round
gear D as the thigh swings. Where the thigh swings nearly as fast as the cam turns, the cam all but stops at one
phase and its track has a cusp (no roller can follow it) or turns back. With A twice D's size, D turns twice per
cycle (the belt up the thigh is chosen for it) and the thigh's swing takes half as much off the cam's turn.
Measured on 09_01 slowed to 0.6x (a generated variant): the right shin's cam found no track at one to one (its
curvature 1.5 mm where the roller needs 3.7) and left its four-bar's 10.4 deg; through 14 : 28 it is replayed
within 1 deg.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import clip_path
from variants import speed, write_variant

from solver.cam import (
    CamModuleSettings,
    CamStatus,
    cam_angle,
    choose_cam,
    eval_series,
    plan_cam_module,
    track_figures,
)
from solver.mechanism.model import Belt, Mesh, SpurGear

N = 360
T = np.linspace(0.0, 1.0, N + 1)
KNEE = 0.6 * np.sin(2 * np.pi * T) + 0.35 * np.sin(4 * np.pi * T + 1.0)  # two flexions per cycle


@pytest.mark.parametrize("swing", [0.9, 1.1])
def test_a_parent_swinging_near_the_cams_speed_gets_gear_a_twice_gear_d(swing):
    """A parent whose swing peaks at 0.9 (the cam all but stops: no track) and 1.1 (it turns back) of the cam's
    one turn per cycle: refused one to one, planned through a gear A twice D's size within every limit, and the
    knee through the gears is the target."""
    parent = swing * np.sin(2 * np.pi * T)
    one = plan_cam_module(KNEE, cam_angle(-1, parent), 100.0, 1.5)
    assert one.status in (CamStatus.NO_GEOMETRY, CamStatus.INPUT_REVERSES)
    theta = cam_angle(-1, parent, 2)
    # The parent's swing is halved in the cam's turn: the cam now always turns the same way.
    assert np.all(np.diff(theta) < 0)
    m = plan_cam_module(KNEE, theta, 100.0, 1.5, reduction=2)
    assert m.status is CamStatus.OK, m.message
    assert m.reduction == 2 and m.teeth_a == 2 * m.teeth_d >= 28
    s = CamModuleSettings()
    xa = 1.5 * (m.teeth_d + m.teeth_a) / 2  # A at the two gears' centre distance from D
    mu, rho, _rmin, _rmax = track_figures(m.series, np.array([m.follower_mm[0] - xa, m.follower_mm[1]]), m.arm_mm)
    assert mu <= s.max_pressure_deg + 0.5
    assert rho >= s.roller_mm + s.running_mm / 2 + s.curvature_margin_mm - 0.2
    assert m.outer_radius_mm <= 100.0 - xa
    follower = eval_series(m.series, theta)
    knee = -(follower - follower[0]) * m.teeth_f / m.teeth_k + m.link0_rad
    assert np.degrees(np.sqrt(np.mean((knee - KNEE) ** 2))) < 0.1
    # The choice tries one to one first, then two, and says which it took.
    c = choose_cam("l", "shin", KNEE, 8.0, -1, parent, 100.0, 1.5, 2.0, reductions=(1, 2))
    assert c.chosen and c.module.reduction == 2 and f"gears D {m.teeth_d} : A {m.teeth_a}" in c.reason
    assert not choose_cam("l", "shin", KNEE, 8.0, -1, parent, 100.0, 1.5, 2.0).chosen  # one to one only


@pytest.fixture(scope="module")
def slow_run(tmp_path_factory):
    """09_01 at 0.6x speed, solved as a user would (``cadgen.solve``)."""
    from cadgen.api import solve

    folder = tmp_path_factory.mktemp("slow_run")
    return solve(write_variant(clip_path("09_01"), speed(0.6), folder), fit_workers=1)


def test_the_slow_runs_right_shin_is_replayed_through_the_reduction(slow_run):
    """The mechanism as built: gears D 14 : A 28 meshing at -1/2, the knee's module turning twice per cycle (the
    belt up the thigh 2 : 1), and the shin within 1.5 deg RMS where its four-bar left 10; every bone within the
    issue's figures. The shin's figure also needs the thigh's rocker angle continuous in the kinematic model:
    wrapped by its arctangent, a 2 pi jump turned gear A, at half D's speed, half a turn out (seen: the shin 47
    deg RMS as built)."""
    mech, final = slow_run.mechanism, slow_run.final
    cams = mech.limb("right_leg").cams
    assert cams is not None and cams["shin"].reduction == 2 and cams["shin"].fourbar_rms_deg > 8.0
    d, a = mech.part("right_leg/m2/D"), mech.part("right_leg/m2/A")
    assert isinstance(d, SpurGear) and isinstance(a, SpurGear) and a.teeth == 2 * d.teeth
    mesh = next(j for j in mech.joints_of(Mesh) if j.parent == d.id and j.child == a.id)
    assert mesh.ratio == pytest.approx(-0.5)
    # D and A as placed are their centre distance apart.
    da = np.hypot(*(np.subtract(a.position_mm, d.position_mm)))
    assert da == pytest.approx(mech.gear_module_mm * (d.teeth + a.teeth) / 2, abs=1e-6)
    assert abs(mech.limb("right_leg").fit["shin"].turns) == 2
    belt = mech.part("right_leg/m1/Q")
    assert isinstance(belt, Belt)
    p, r = (mech.part(q).teeth for q in belt.pulleys)
    assert p == 2 * r  # D_2 (on J_1, with R) turns twice for each turn of D_1 (with P)
    assert final["right_leg"]["shin"] < 1.5
    rms = [v for bones in final.values() for v in bones.values()]
    assert float(np.median(rms)) <= 1.5 and max(rms) <= 6.0


def test_the_roller_rides_the_reduced_cams_track(slow_run):
    """At every sampled crank angle the roller is on the path the track is cut round."""
    from test_cam_module import roller_gaps

    gaps = roller_gaps(slow_run.mechanism)
    assert set(gaps) == {"left_leg/m2/cam_inner", "right_leg/m2/cam_inner"}
    assert max(gaps.values()) < 0.05, gaps


def test_gears_modelled_at_the_wrong_ratio_are_refused_and_would_leave_the_track(slow_run):
    """Planted: the mesh of D and A at -1, as if A had D's teeth. The document is refused (the ratio is not the
    teeth's), and the shin it would make is far off the clip's."""
    from cadgen.mechfile import validate_mechanism
    from cadgen_base.errors import CadgenError
    from solver.mechanism import final_fidelity
    from solver.mechanism.model import Mechanism

    mech = slow_run.mechanism
    joints = tuple(dataclasses.replace(j, ratio=-1.0) if isinstance(j, Mesh) and j.child == "right_leg/m2/A" else j
                   for j in mech.joints)
    bad = dataclasses.replace(mech, joints=joints)
    with pytest.raises(CadgenError, match="not that of the gears' teeth"):
        validate_mechanism(json.loads(bad.dumps()))
    assert final_fidelity(Mechanism.from_json(json.loads(bad.dumps())), slow_run.fit)["right_leg"]["shin"] > 5.0
    validate_mechanism(json.loads(mech.dumps()))  # the real one passes


# The reduced cam's solids (gears D and A, the track, the follower) in the STEP and the check, clear with the
# roller verified in its track: tests/test_root_cam.py's build of the jumping jacks, whose left elbow has one.


def _without_5mm_bore_large_pulleys(folder):  # noqa: ANN001, ANN202
    """A copy of the catalogue without the 40- and 60-tooth pulleys of 5 mm bore (the catalogue before them)."""
    import shutil
    from pathlib import Path

    src = Path(__file__).resolve().parent.parent / "parts_catalog"
    for f in src.glob("*.csv"):
        shutil.copy(f, folder / f.name)
    rows = (folder / "pulleys_gt2.csv").read_text().splitlines(keepends=True)
    (folder / "pulleys_gt2.csv").write_text("".join(r for r in rows if not r.startswith(("GT2-40T-6-B5",
                                                                                          "GT2-60T-6-B5"))))
    return folder


def test_the_belt_up_the_reduced_knees_thigh_keeps_room_for_its_tensioner(slow_run, tmp_path):
    """Belt Q_1 up the thigh runs 2 : 1 for a knee through gears D : A 1 : 2. On its 42.7 mm span 32 : 16 teeth
    (the only 2 : 1 pair with the crank shaft's 5 mm bore on P_1 before the 40-tooth 5 mm pulley) keep 7.4 teeth
    on the small pulley, and an idler pushed in left fewer than 6 at every place tried: the belt had no
    tensioner. The layout now prefers a pair that leaves the push its teeth (40 : 20), and the idler is in.
    Planted: the catalogue without the 5 mm 40- and 60-tooth pulleys solves as before (32 : 16, no tensioner),
    not as an infeasible layout."""
    from cadgen.api import solve
    from solver.layout import MIN_TEETH_IN_MESH
    from solver.mechanism.model import Idler
    from solver.mechanism.tension import tension_summary

    def q1(mech):  # noqa: ANN001, ANN202
        belt = mech.part("right_leg/m1/Q")
        teeth = [mech.part(q).teeth for q in belt.pulleys]
        idler = next((q for q in mech.parts_of(Idler) if q.belt == belt.id), None)
        return teeth, idler

    teeth, idler = q1(slow_run.mechanism)
    assert teeth[0] == 2 * teeth[1] >= 40 and idler is not None
    assert idler.wrap_deg * min(teeth) / 360.0 >= MIN_TEETH_IN_MESH - 1e-6  # on the smaller pulley, pushed in
    assert "right_leg/m1/Q" not in tension_summary(slow_run.mechanism)["untensioned"]

    folder = tmp_path / "catalog"
    folder.mkdir()
    src = write_variant(clip_path("09_01"), speed(0.6), tmp_path)
    doc = json.loads(src.read_text())
    doc["layout"] = {"catalog": str(_without_5mm_bore_large_pulleys(folder))}
    src.write_text(json.dumps(doc))
    teeth, idler = q1(solve(src, fit_workers=1).mechanism)
    assert teeth == [32, 16] and idler is None
