"""The cam module (issue 14): laid out on its parent link, chosen per joint, in the kinematic model, replaying
the walker's shins (which one four-bar cannot), and real in every output: the STEP, the DXF, the BOM, the guide,
the report and the check, which verifies the roller in its track on the solids (and catches a planted defect).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from conftest import ROOT
from cadgen_base.errors import DesignError
from solver.cam import (
    CamModuleSettings,
    CamStatus,
    cam_angle,
    choose_cam,
    eval_series,
    fit_series,
    plan_cam_module,
    track_figures,
    track_pitch_curve,
)
from solver.mechanism.model import Cam, CamPlate, Follower, Roller

N = 360
T = np.linspace(0.0, 1.0, N + 1)


@pytest.fixture(scope="module")
def cam_walker(walker_solution):
    """The shipped walker as solved (``fit.cams`` is ``auto`` by default; shared with the other tests)."""
    assert walker_solution.design.fit.cams == "auto"
    return walker_solution


def test_fit_series_recovers_a_known_function_from_uneven_samples():
    """The follower's angle as a function of the cam's, known only at the phases (where the cam turns unevenly
    as its link swings), comes back as its Fourier series."""
    theta = -(2 * np.pi * T + 0.4 * np.sin(2 * np.pi * T))  # one turn, the other way, unevenly
    f = lambda th: 0.2 + 0.3 * np.sin(th) + 0.1 * np.cos(2 * th) - 0.05 * np.sin(5 * th)  # noqa: E731
    series = fit_series(theta, f(theta), 8)
    grid = np.linspace(0, 2 * np.pi, 97)
    assert eval_series(series, grid) == pytest.approx(f(grid), abs=2e-3)


def test_a_double_flex_gets_a_cam_within_the_limits():
    """Two flexions per cycle (a knee): the layout meets the pressure angle, the track's curvature and the
    hub, and what the roller follows is the target through the gears (the series read back)."""
    target = 0.6 * np.sin(2 * np.pi * T) + 0.35 * np.sin(4 * np.pi * T + 1.0)
    m = plan_cam_module(target, cam_angle(1, np.zeros(N + 1)), 80.0, 1.5)
    s = CamModuleSettings()
    assert m.status is CamStatus.OK, m.message
    assert m.rms_deg < 0.01  # two harmonics: kept exactly by the truncation
    mu, rho, rmin, rmax = track_figures(m.series, np.array([m.follower_mm[0] - 1.5 * m.teeth_a, m.follower_mm[1]]),
                                        m.arm_mm)
    assert mu <= s.max_pressure_deg + 0.5
    assert rho >= s.roller_mm + s.running_mm / 2 + s.curvature_margin_mm - 0.2
    assert m.outer_radius_mm <= 80.0 - 1.5 * m.teeth_a
    # The knee turns -z_F/z_K times the follower: the follower's swing, scaled back, is the target's.
    follower = eval_series(m.series, 2 * np.pi * T)
    knee = -(follower - follower[0]) * m.teeth_f / m.teeth_k + m.link0_rad
    assert np.degrees(np.sqrt(np.mean((knee - target) ** 2))) < 0.05


def test_a_cheap_degree_keeps_the_four_bar():
    target = 0.6 * np.sin(2 * np.pi * T) + 0.35 * np.sin(4 * np.pi * T + 1.0)
    cheap = choose_cam("l", "shin", target, 3.0, 1, np.zeros(N + 1), 80.0, 1.5, parts_per_degree=0.5)
    assert not cheap.chosen and "parts" in cheap.reason and cheap.module.status is CamStatus.OK
    assert not choose_cam("l", "shin", target, 3.0, 1, np.zeros(N + 1), 80.0, 1.5, parts_per_degree=2.0).chosen
    worth = choose_cam("l", "shin", target, 5.0, 1, np.zeros(N + 1), 80.0, 1.5, parts_per_degree=2.0)
    assert worth.chosen  # 5 deg saved, worth 10 parts at 2 a degree, for the 7 it adds
    # A four-bar turning twice per cycle: the cam is planned turning once, the same way.
    twice = choose_cam("l", "shin", target, 8.0, -2, np.zeros(N + 1), 80.0, 1.5, parts_per_degree=2.0)
    assert twice.chosen and twice.module.series == choose_cam(
        "l", "shin", target, 8.0, -1, np.zeros(N + 1), 80.0, 1.5, parts_per_degree=2.0).module.series


def test_a_knee_the_four_bar_turned_twice_gets_a_cam_turning_once():
    """002_01 (walker_cc): the fit turns both shins' four-bars twice per cycle. The cams turn once: the layout is
    solved again for the new belt ratio, and the shins are replayed as built within 1 deg RMS."""
    from cadgen.api import solve
    from solver.mechanism.model import Belt

    sol = solve(ROOT / "examples" / "walker_cc" / "design.json", fit_workers=1)
    for leg in ("left_leg", "right_leg"):
        assert abs(next(b for b in sol.fit.chain(leg).bones if b.name == "shin").module.turns) == 2
        limb = sol.mechanism.limb(leg)
        assert limb.cams is not None and "shin" in limb.cams and abs(limb.fit["shin"].turns) == 1
        assert abs(limb.fit["thigh"].turns) == 1
        belt = sol.mechanism.part(f"{leg}/m1/Q")
        assert isinstance(belt, Belt)
        pulleys = [sol.mechanism.part(q).teeth for q in belt.pulleys]
        assert pulleys[0] == pulleys[1]  # one turn of the shin's module per turn of the thigh's
        assert sol.final[leg]["shin"] < 1.0


def test_a_too_short_link_is_refused_with_a_reason():
    target = 0.6 * np.sin(2 * np.pi * T) + 0.35 * np.sin(4 * np.pi * T + 1.0)
    m = plan_cam_module(target, cam_angle(1, np.zeros(N + 1)), 30.0, 1.5)
    assert m.status is CamStatus.NO_GEOMETRY and "30 mm link" in m.message


def test_the_walker_shins_are_replayed_by_cams(cam_walker):
    """Issue 14's figures on the walker, as built (the whole mechanism simulated from the crank): the shins
    within 1.5 deg RMS where their four-bars left 7-8, every bone's median within 1.5 and the worst within 6."""
    mech = cam_walker.mechanism
    final = cam_walker.final
    for leg in ("left_leg", "right_leg"):
        cams = mech.limb(leg).cams
        assert cams is not None and set(cams) == {"shin"}
        assert cams["shin"].fourbar_rms_deg > 6.0
        assert final[leg]["shin"] < 1.5
        assert cams["shin"].max_pressure_deg <= 30.0
    rms = [v for bones in final.values() for v in bones.values()]
    assert float(np.median(rms)) <= 1.5 and max(rms) <= 6.0


def test_the_cam_module_is_whole_in_the_model(cam_walker):
    """Every cam joint names its track, follower and roller; the document passes the schema and the reference
    checks and reads back to the same bytes."""
    from cadgen.mechfile import validate_mechanism
    from solver.mechanism.model import Mechanism

    mech = cam_walker.mechanism
    cams = list(mech.joints_of(Cam))
    assert len(cams) == 2
    for j in cams:
        assert isinstance(mech.part(j.parent), CamPlate) and isinstance(mech.part(j.child), Follower)
        roller = mech.part(j.roller)
        assert isinstance(roller, Roller) and roller.on == j.child and roller.track == j.parent
        module = j.parent.rsplit("/", 1)[0]
        roles = {p.role for p in mech.parts_of(CamPlate) if p.id.startswith(module + "/")}
        assert roles == {"back", "inner", "ring"}
    doc = mech.to_json()
    again = validate_mechanism(doc)
    assert again.dumps() == mech.dumps() == Mechanism.from_json(json.loads(mech.dumps())).dumps()


def roller_gaps(mech, samples: int = 90) -> dict[str, float]:
    """Per cam joint (its inner cam), the farthest the roller's centre, seen from the turning cam at ``samples``
    crank angles, is from the path its track is cut round (:func:`solver.cam.track_pitch_curve`), mm."""
    from solver.kinematics import simulate

    poses = simulate(mech, np.linspace(0, 2 * np.pi, samples, endpoint=False))
    out = {}
    for j in mech.joints_of(Cam):
        cam, fol, roller = mech.part(j.parent), mech.part(j.child), mech.part(j.roller)
        a = np.asarray(cam.position_mm)
        path = track_pitch_curve(j.series, np.asarray(fol.position_mm) - a, j.arm_mm,
                                 np.linspace(0, 2 * np.pi, 20000, endpoint=False))
        c = poses.part_center[roller.id] - poses.part_center[cam.id]
        ang = -poses.part_angle[cam.id]
        seen = np.stack([np.cos(ang) * c[:, 0] - np.sin(ang) * c[:, 1],
                         np.sin(ang) * c[:, 0] + np.cos(ang) * c[:, 1]], axis=1)
        gap = np.min(np.linalg.norm(seen[:, None, :] - path[None, :, :], axis=2), axis=1)
        assert gap.shape == (samples,)
        out[j.parent] = float(gap.max())
    return out


def test_the_roller_rides_on_the_track_the_plates_are_cut_to(cam_walker):
    """At every sampled crank angle the roller's centre, seen from the turning cam, lies on the path the track is
    cut round (:func:`solver.cam.track_pitch_curve` of the joint, what the CAD offsets), and each track edge is
    the roller's radius plus half the running clearance from it."""
    gaps = roller_gaps(cam_walker.mechanism)
    assert len(gaps) == 2 and max(gaps.values()) < 0.05, gaps


def test_a_wrong_series_is_seen_in_the_fidelity(cam_walker):
    """Planted: the kinematic model reads the cam joint's series, so a cam cut 3 deg wrong in its first harmonic
    replays the shin measurably worse."""
    from solver.mechanism import final_fidelity

    mech = cam_walker.mechanism
    j = next(mech.joints_of(Cam))
    bad = list(j.series)
    bad[1] += math.radians(3.0)
    planted = mech.replace(joints=tuple(dataclasses.replace(q, series=tuple(bad)) if q is j else q
                                        for q in mech.joints))
    leg = mech.part(j.parent).limb
    assert final_fidelity(planted, cam_walker.fit)[leg]["shin"] > cam_walker.final[leg]["shin"] + 1.0


def test_cams_off_builds_four_bars_only(tmp_path):
    """``fit.cams`` ``off``: every moving bone a four-bar, as before cams; the walker's default (auto) has them."""
    from cadgen.api import solve
    from solver.mechanism.model import FourBar

    d = tmp_path / "design.json"
    d.write_text(json.dumps({"name": "walker_off", "motion": {"bvh": str(ROOT / "examples" / "clips" / "07_01.bvh")},
                             "fit": {"cams": "off"}}))
    mech = solve(d, fit_workers=1).mechanism
    assert not list(mech.joints_of(Cam)) and all(lb.cams is None for lb in mech.limbs)
    assert sum(1 for _ in mech.joints_of(FourBar)) == 8


def test_the_shipped_walker_has_its_cams(walker_solution):
    assert {(p.limb, p.role) for p in walker_solution.mechanism.parts_of(CamPlate)} == {
        (leg, role) for leg in ("left_leg", "right_leg") for role in ("back", "inner", "ring")}


@pytest.fixture(scope="module")
def cam_built(cam_walker, tmp_path_factory):
    """The cam walker's outputs (the check at 24 angles)."""
    from cadgen.api import build

    out = tmp_path_factory.mktemp("cam_out") / "walker_cam"
    res = build(cam_walker, out, check_samples=24)
    return res, out


def test_the_cam_module_is_in_every_output(cam_built):
    from test_cad import _step_leaves

    res, out = cam_built
    mech = res.mechanism
    ids = [f"{leg}/m2/{x}" for leg in ("left_leg", "right_leg")
           for x in ("cam_inner", "cam_ring", "cam_back", "follower", "K", "roller", "pin_roller", "ring_bond")]
    leaves = _step_leaves(out / "assembly.step")
    for pid in ids:
        name = pid.replace("/", "_")  # the STEP's names; a pair of pins is two solids, _1 and _2
        assert name in leaves or {name + "_1", name + "_2"} <= set(leaves), pid
    for pid in (q for q in ids if q.rsplit("/", 1)[1] in ("cam_inner", "cam_ring", "cam_back", "follower", "K")):
        assert (out / "parts" / (pid.replace("/", "_") + ".dxf")).is_file(), pid
    bom = (out / "bom.csv").read_text()
    roller = mech.part("left_leg/m2/roller").catalog_id
    assert any(line.startswith(roller) or f",{roller}," in line for line in bom.splitlines()), bom[:400]
    report = json.loads((out / "collision.json").read_text())
    assert report["ok"], report
    assert sum(f["kind"] == "cam" for f in report["fits"]) == 4 and report["cams"] == []
    assert "This module is a cam" in (out / "guide.html").read_text()
    assert "### Cam modules" in (out / "report.md").read_text()
    for leg in ("left_leg", "right_leg"):
        assert res.figures["summary"]["final_worst_rms_deg"] <= 6.0
        assert mech.limb(leg).cams["shin"].rms_deg < 1.5


def test_the_track_cut_is_the_roller_path_offset(cam_built):
    """Read off the DXF: every vertex of the ring's track and of the inner cam's edge lies the roller's radius
    plus half the running clearance (and half the kerf) from the path the kinematic model drives the roller
    along."""
    import ezdxf

    from cadgen.fabrication import Fabrication

    res, out = cam_built
    mech = res.mechanism
    kerf = Fabrication().kerf_mm
    j = next(q for q in mech.joints_of(Cam) if q.parent.startswith("left_leg/"))
    inner, fol, roller = mech.part(j.parent), mech.part(j.child), mech.part(j.roller)
    path = track_pitch_curve(j.series, np.asarray(fol.position_mm) - np.asarray(inner.position_mm), j.arm_mm,
                             np.linspace(0, 2 * np.pi, 20000, endpoint=False))
    off = roller.outer_mm / 2 + j.running_mm / 2
    # Both edges move towards the path by half the kerf: the ring's track is a hole (cut smaller), the inner
    # cam's edge an outline (cut larger).
    want = off - kerf / 2
    for name in ("cam_ring", "cam_inner"):
        doc = ezdxf.readfile(out / "parts" / f"left_leg_m2_{name}.dxf")
        polys = [np.array([(v[0], v[1]) for v in e.get_points("xy")]) for e in doc.modelspace().query("LWPOLYLINE")]
        track = max(polys, key=len)  # the dense polygon (the disc's outline and the holes have fewer vertices)
        d = np.min(np.linalg.norm(track[:, None, :] - path[None, ::10, :], axis=2), axis=1)
        assert abs(float(d.min()) - want) < 0.05 and abs(float(d.max()) - want) < 0.05, \
            (name, float(d.min()), float(d.max()), want)


def test_a_ring_pinned_on_turned_is_caught(cam_built):
    """Planted: the ring sits a little turned on its back disc (its pins' holes cut there too): the roller's
    track no longer lines up, and the check says so (roller off its track; the roller overlaps the ring)."""
    from cadgen.collide import check_collisions
    from cadgen.fabrication import Fabrication

    res, _out = cam_built
    mech = res.mechanism
    ring = mech.part("left_leg/m2/cam_ring")
    planted = mech.replace_part(dataclasses.replace(ring, angle0_rad=ring.angle0 + 0.06))
    rep = check_collisions(planted, Fabrication(), samples=8)
    assert not rep.ok
    assert any(r["cam"] == "left_leg/m2/cam_inner" for r in rep.cams), rep.cams
    assert any({c.a, c.b} == {"left_leg/m2/roller", "left_leg/m2/cam_ring"} for c in rep.collisions)
