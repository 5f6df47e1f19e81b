"""A cam module on a root joint (a thigh, an upper arm): its track on the body plate, laid out where the layout
put gear D_1 and turned to the direction of D_1 to J_1; the next bone's cam planned on the motion the root cam
makes; the root's back disc clear of what the first link carries in its layer. The jumping jacks' thighs, whose
four-bars leave 3.5-4 deg, are replayed by such cams where a degree is worth 3 parts.
"""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import ROOT
from solver.cam import choose_cam
from solver.geometry import capsule_distance
from solver.layout import LayoutSettings
from solver.mechanism import build as B
from solver.mechanism import final_fidelity
from solver.mechanism.model import Cam, CamPlate

LEGS = ("left_leg", "right_leg")


@pytest.fixture(scope="module")
def jacks(tmp_path_factory):
    """The jumping jacks with a degree worth 3 parts: both thighs get cams (at the default 2 the right thigh's
    four-bar, 3.5 deg, keeps it: the cam would save 3.3 deg, worth 6.6 parts of the 7 it adds)."""
    from cadgen.api import solve

    design = tmp_path_factory.mktemp("jacks") / "design.json"
    clip = ROOT / "examples" / "clips" / "23_15.bvh"
    design.write_text(json.dumps({"name": "jumping_jacks", "motion": {"bvh": str(clip)},
                                  "fit": {"parts_per_degree": 3}}))
    return solve(design, fit_workers=1)


def test_the_jumping_jacks_thighs_are_replayed_by_cams_on_the_body_plate(jacks):
    """As built (the whole mechanism simulated from the crank): each thigh within 0.5 deg RMS where its four-bar
    left more than 3, and each shin's cam, turning with the thigh the root cam moves, within 0.6."""
    mech, final = jacks.mechanism, jacks.final
    for leg in LEGS:
        cams = mech.limb(leg).cams
        assert cams is not None and set(cams) == {"thigh", "shin"}
        assert cams["thigh"].fourbar_rms_deg > 3.0 and final[leg]["thigh"] < 0.5
        assert final[leg]["shin"] < 0.6
        assert cams["thigh"].max_pressure_deg <= 30.0
        # The root cam's parts stand on the body plate, its joint on J_1, its child link the thigh.
        assert {p.carrier for p in mech.parts_of(CamPlate) if p.id.startswith(f"{leg}/m1/")} == {"body"}
        j = next(q for q in mech.joints_of(Cam) if q.parent == f"{leg}/m1/cam_inner")
        assert mech.part(j.child).carrier == "body"
        mount = next(q for q in mech.joints if q.kind == "mount" and q.child == f"{leg}/l1")
        assert mount.parent == f"{leg}/m1/K"


def test_a_root_cam_left_in_its_planning_frame_replays_the_thigh_wrong(jacks):
    """Planted: the root cam's series as planned (D to J along +x) instead of turned to where D_1 and J_1 lie on
    the body plate: the kinematic model reads it, and the thigh is off by far more than a degree."""
    mech = jacks.mechanism
    planned = jacks.codesign.cams[("left_leg", "thigh")].module
    j = next(q for q in mech.joints_of(Cam) if q.parent == "left_leg/m1/cam_inner")
    planted = mech.replace(joints=tuple(dataclasses.replace(q, series=tuple(planned.series)) if q is j else q
                                        for q in mech.joints))
    assert final_fidelity(planted, jacks.fit)["left_leg"]["thigh"] > jacks.final["left_leg"]["thigh"] + 5.0


def test_the_shin_cam_is_planned_on_the_thigh_the_root_cam_makes(jacks):
    """Planted: the shin's cam planned on the thigh its four-bar would make (what the knee's cam saw before root
    cams): built on the root cam's thigh, the shin replays measurably worse."""
    co = jacks.codesign
    fit, lay = co.fit, co.layout
    s = LayoutSettings()
    room, plan = B._cam_plan(s)
    bone, turn, link, child, _ = B._cam_args(fit.chain("left_leg"), lay)
    stale = choose_cam("left_leg", bone.name, bone.target, bone.rms_deg, bone.module.turns, turn, link,
                       s.gear_module_mm, 2.0, room, plan, child_mm=child)
    assert stale.chosen
    cams = {**co.cams, ("left_leg", "shin"): stale}
    mech = B.build_mechanism(jacks.mechanism.name, jacks.analysis, fit, lay, s, None, cams)
    assert final_fidelity(mech, jacks.fit)["left_leg"]["shin"] > jacks.final["left_leg"]["shin"] + 1.0


def _ring_clearance(module, link: float, child: float, knee: np.ndarray, bars) -> float:  # noqa: ANN001
    """Least room between a cam's ring (round A) and bars carried by the child link over its swing (3 deg
    beyond, as the planner takes it), less the ring's radius."""
    flex = np.concatenate([knee, knee - np.radians(3.0), knee + np.radians(3.0)])
    c, s = np.cos(flex), np.sin(flex)
    a = np.broadcast_to(np.array([-(link - 1.75 * module.teeth_a), 0.0]), (flex.size, 2))  # A seen from J
    gaps = [capsule_distance(a, np.stack([c * x0 - s * y0, s * x0 + c * y0], 1),
                             np.stack([c * x1 - s * y1, s * x1 + c * y1], 1), r0, r1).min()
            for x0, y0, r0, x1, y1, r1 in bars]
    return float(min(gaps)) - module.outer_radius_mm


def _left_hip(jacks):  # noqa: ANN001, ANN202
    """The jumping jacks' left hip as the root cam's planner sees it: ``plan(carried, under)`` plans its cam,
    with what the thigh carries as the solve found it (``bars``, ``stops``)."""
    co = jacks.codesign
    s = LayoutSettings()
    room, plan = B._cam_plan(s)
    bone, turn, link, child, gd = B._cam_args(co.fit.chain("left_leg"), co.layout, root=True)
    target = bone.target - gd
    bars, stops = B._carried(co.fit.chain("left_leg"), co.layout, co.cams[("left_leg", "shin")],
                             s.gear_module_mm, room)

    def plan_with(carried=(), under=()):  # noqa: ANN001, ANN202
        return choose_cam("left_leg", bone.name, target, bone.rms_deg, bone.module.turns, turn, link,
                          s.gear_module_mm, 2.0, room, plan, child_mm=child, carried=carried, under=under).module

    return SimpleNamespace(plan=plan_with, link=link, child=child, target=target, room=room, s=s, bars=bars,
                           stops=stops)


def test_a_root_cam_keeps_clear_of_what_its_link_carries_in_the_back_discs_layer(jacks):
    """The next module's gears D_2 and A_2 turn with the thigh in the root cam's back disc's layer. Given them as
    a bar the thigh carries, the planner keeps the ring (and the back disc, as large) the clearance from it over
    the whole swing. Planted: a bar that reaches into the ring the planner would make without it; with it the
    ring it makes keeps clear (or none is made)."""
    h = _left_hip(jacks)
    link, child, target, s = h.link, h.child, h.target, h.s
    made = h.plan(h.bars, h.stops)
    assert made.status.value == "ok" and _ring_clearance(made, link, child, target, h.bars) >= s.clearance_mm - 1e-6
    free = h.plan()
    g_aj = link - s.gear_module_mm * free.teeth_a
    tip = g_aj - free.outer_radius_mm + 3.0  # a gear on J reaching 3 mm into that ring
    big = ((0.0, 0.0, tip, 1e-3, 0.0, tip),)
    assert _ring_clearance(free, link, child, target, big) < 0.0
    held = h.plan(big)
    assert held.status.value != "ok" or _ring_clearance(held, link, child, target, big) >= s.clearance_mm - 1e-6


def test_a_root_cams_ring_keeps_clear_of_the_link_plate_grown_round_a_knee_cams_axle(jacks):
    """A knee cam's follower axle F_2 stands in the thigh's plate off its axis, and the plate is cut round it: in
    the track's layer the ring must clear that bulge too (walker_cc at 0.6x speed, co-designed, once put its hip
    cam's ring 2 mm into the thigh's plate there). Planted: a knee cam whose F_2 lies towards the ring the
    planner would make without the bulge; given what the thigh then carries, the ring keeps clear."""
    h = _left_hip(jacks)
    link, child, target, s, room = h.link, h.child, h.target, h.s, h.room
    free = h.plan()
    g_aj = link - s.gear_module_mm * free.teeth_a
    m = float(np.mean(target))
    ax, ay = np.cos(-m) * -g_aj, np.sin(-m) * -g_aj  # A seen from J, in the thigh's frame at its mean angle
    d = g_aj - free.outer_radius_mm - room.plate_mm + 3.0  # F_2 there: the plate round it 3 mm into the ring
    knee = jacks.codesign.cams[("left_leg", "shin")]
    moved = dataclasses.replace(knee, module=dataclasses.replace(knee.module, follower_mm=(ax / g_aj * d,
                                                                                           ay / g_aj * d)))
    bars, stops = B._carried(jacks.codesign.fit.chain("left_leg"), jacks.codesign.layout, moved,
                             s.gear_module_mm, room)
    assert _ring_clearance(free, link, child, target, bars) < 0.0
    held = h.plan(bars)
    assert held.status.value != "ok" or _ring_clearance(held, link, child, target, bars) >= s.clearance_mm - 1e-6


def _follower_clearance(module, link: float, knee: np.ndarray, stops, pin_boss: float) -> float:  # noqa: ANN001
    """Least room between a cam's follower (its gear's tip circle, or its arm out to the roller's pin and the
    boss round it, as a disc round F) and stops carried by the child link, over its swing and 3 deg beyond."""
    flex = np.concatenate([knee, knee - np.radians(3.0), knee + np.radians(3.0)])
    c, s = np.cos(flex), np.sin(flex)
    fx, fy = module.follower_mm
    reach = max(1.75 * (module.teeth_f / 2 + 1), module.arm_mm + pin_boss)
    return float(min(np.min(np.hypot(fx - (link + c * x - s * y), fy - (s * x + c * y))) - r for x, y, r in stops)
                 - reach)


def test_a_root_cams_follower_keeps_clear_of_the_stops_under_the_link(jacks):
    """The next module's axles stand in the thigh's plate with a stop on their lower ends, in the layer where the
    root cam's follower turns (walker_cc's co-designed thigh cam once left two of them with no room for one:
    the check found the axles unheld). Given as circles the thigh carries, the planner keeps the follower
    clear of them. Planted: a stop where the follower the planner would make without it turns; with it the
    follower it makes keeps clear (or none is made)."""
    h = _left_hip(jacks)
    link, target, s, room = h.link, h.target, h.s, h.room
    boss = room.pin_room_mm / 2
    made = h.plan(h.bars, h.stops)
    assert made.status.value == "ok"
    assert _follower_clearance(made, link, target, h.stops, boss) >= s.clearance_mm - 1e-6
    free = h.plan(h.bars)
    # A stop on the link right where the free follower's axle F stands at the thigh's mean angle.
    fx, fy = free.follower_mm
    m = float(np.mean(target))
    x0, y0 = fx - link, fy  # F seen from J
    x, y = np.cos(-m) * x0 - np.sin(-m) * y0, np.sin(-m) * x0 + np.cos(-m) * y0
    planted = ((x, y, room.stop_mm / 2),)
    assert _follower_clearance(free, link, target, planted, boss) < 0.0
    held = h.plan(h.bars, planted)
    assert held.status.value != "ok" or _follower_clearance(held, link, target, planted, boss) >= \
        s.clearance_mm - 1e-6


@pytest.fixture(scope="module")
def jacks_built(jacks, tmp_path_factory):
    from cadgen.api import build

    out = tmp_path_factory.mktemp("jacks_out") / "jacks"
    return build(jacks, out, check_samples=12), out


def test_the_root_cam_is_in_every_output(jacks_built):
    """The root cams' plates, follower, knee gear and roller are solids in the STEP, the laser parts have
    DXFs, the roller is in the BOM, and the check verifies each roller in its track (5 cams: the hips', the
    knees' and the left elbow's, whose gear A is twice its gear D: the upper arm swings too fast for one to one)
    and finds the assembly clear."""
    from test_cad import _step_leaves

    res, out = jacks_built
    leaves = set(_step_leaves(out / "assembly.step"))
    for leg in LEGS:
        for x in ("cam_inner", "cam_ring", "cam_back", "follower", "K", "roller"):
            name = f"{leg}_m1_{x}"
            assert name in leaves, name
            if x != "roller":
                assert (out / "parts" / f"{name}.dxf").is_file(), name
    roller = res.mechanism.part("left_leg/m1/roller").catalog_id
    assert roller in (out / "bom.csv").read_text()
    report = json.loads((out / "collision.json").read_text())
    assert report["ok"], {k: report[k] for k in ("collisions", "cams") if k in report}
    cams = list(res.mechanism.joints_of(Cam))
    assert sorted(j.parent for j in cams) == ["left_arm/m2/cam_inner", "left_leg/m1/cam_inner",
                                              "left_leg/m2/cam_inner", "right_leg/m1/cam_inner",
                                              "right_leg/m2/cam_inner"]
    assert sum(f["kind"] == "cam" for f in report["fits"]) == 2 * len(cams) and report["cams"] == []  # two a cam
    d, a = (res.mechanism.part(f"left_arm/m2/{x}") for x in ("D", "A"))
    assert a.teeth == 2 * d.teeth and res.mechanism.limb("left_arm").cams["forearm"].reduction == 2
    for x in ("cam_inner", "cam_ring", "cam_back", "follower", "K", "roller", "D", "A"):
        assert f"left_arm_m2_{x}" in leaves, x
