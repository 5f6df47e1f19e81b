"""Building the mechanism from the analysis, the motion fit and the layout.

:func:`build_mechanism` lays out every limb's modules (gears D and A, crank B,
coupler H, rocker C, the link plate; belts and pulleys between modules and
from the crank), their layers along the plane normal and the edges of the
kinematic graph, then moves the limb planes apart until no two stacks
overlap, places the coronal limbs' mitre pairs, adds the collars and cuts
each axle to its stack. The result is a :class:`~solver.mechanism.model.Mechanism`.

The parts are first written as their document entries (one literal each, as
``mechanism.json`` will hold them) and read into the typed model once; the
later steps work on the model. Same input, same bytes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from cadgen_base.errors import DesignError
from parts_catalog import Bearing, Catalog, load_catalog
from solver.analysis import _PLANE_BASIS, MotionAnalysis
from solver.geometry import capsule_distance as _capsule_distance, circles_hull, polygon_distance
from solver.kinematics import frame_angle, frame_origin, simulate, to_frame
from solver.cam import (PARTS_ADDED, CamChoice, CamModule, CamModuleSettings, CamRoom, cam_motion, choose_cam,
                        eval_series, track_figures)
from solver.layout import CRANK_SHAFT_MM, Layout, LayoutSettings
from solver.mechanism.model import (
    Axle,
    Belt,
    BevelPair,
    CamPlate,
    Collar,
    CouplerBar,
    CrankBar,
    Follower,
    Limb,
    LinkPlate,
    Mechanism,
    Part,
    Pin,
    Pulley,
    Rigid,
    RockerBar,
    Roller,
    Spacer,
    SpurGear,
    _canonical,
    holds_place,
    turns_with_axle,
)
from solver.motion import MotionFit

# Pins: the four-bar's pivots and the bond of rocker C to its link plate (two pins on a circle round the
# joint, either side of the rocker's axis; the CAD puts a boss on both parts to hold them).
PIN_DIAMETER_MM = 3.0
BOND_PIN_RADIUS_MM = 7.0
BOND_PIN_ANGLE_DEG = 50.0
RUNNING_MM = CamModuleSettings().running_mm  # a cam roller's total clearance in its track


def _r(x: float) -> float:
    return float(round(float(x), 9)) + 0.0


def build_mechanism(
    name: str,
    analysis: MotionAnalysis,
    fit: MotionFit,
    layout: Layout,
    settings: LayoutSettings | None = None,
    sheet_id: str | None = None,
    cams: Mapping[tuple[str, str], CamChoice] | None = None,
) -> Mechanism:
    """Assemble the mechanism.

    Args:
        name: The design's name.
        analysis: The motion analysis.
        fit: The motion fit.
        layout: The layout.
        settings: The layout settings used (catalogue, gear module).
        sheet_id: Catalogue id of the laser sheet (``fabrication.sheet``; default:
            the catalogue's first sheet). Its thickness is every laser part's.
        cams: Per (limb, bone) the cam choice (:func:`choose_cams`); a chosen one is built as a cam module
            instead of its four-bar.

    Returns:
        The mechanism (without fidelity: see :func:`solver.mechanism.attach_fidelity`).
    """
    s = settings or LayoutSettings()
    catalog: Catalog = load_catalog(s.catalog)
    sheet = catalog.sheet(sheet_id)
    T = sheet.thickness_mm
    W = float(s.plate_width_mm)  # a link plate's width as cut (the tensioners and the cams keep clear of it)
    g = layer_gap(catalog)  # room for a spacer washer between layers that turn against each other
    if g > 0 and s.clearance_mm > g + 1e-9:
        raise DesignError(clearance_error(s.clearance_mm, g), field="layout.clearance_mm")
    parts: list[dict[str, Any]] = []
    joints: list[dict[str, Any]] = []
    links: list[dict[str, Any]] = [{"id": "body", "kind": "body", "plane": None}]

    # The crank's sense: most limbs take their drive straight; the others get a reverser gear pair.
    senses = []
    for cf in fit.chains:
        mods = [b.module for b in cf.bones if b.module is not None]
        if mods and layout.limb(cf.name).plane == "sagittal":
            senses.append(-int(math.copysign(1, mods[0].turns)))
    crank_sense = 1 if senses.count(1) >= senses.count(-1) else -1
    crank = {"id": "crank", "axis": [0.0, 1.0, 0.0], "position_mm": [_r(v) for v in layout.crank_mm],
             "sense": crank_sense, "turns_per_cycle": 1}
    parts.append({"id": "crank/shaft", "kind": "axle", "source": "catalog",
                  "catalog_id": _axle_id(catalog, CRANK_SHAFT_MM), "diameter_mm": CRANK_SHAFT_MM, "limb": None,
                  "module": None,
                  "carrier": "body", "axle": "crank/shaft"})
    parts.append({"id": "crank/handle", "kind": "crank_handle", "source": "laser", "limb": None, "module": None,
                  "carrier": "body", "axle": "crank/shaft", "length_mm": 40.0, "width_mm": 12.0})

    limbs_doc = []
    for cf in fit.chains:
        lay = layout.limb(cf.name)
        n, e1, e2 = (np.asarray(v, dtype=float) for v in _PLANE_BASIS[lay.plane])
        side = 1.0 if cf.name.startswith("left") else -1.0
        # Plane normal pointing away from the body's midline for this limb.
        out_normal = n * (side if lay.plane == "sagittal" else 1.0)
        limb = {"name": cf.name, "plane": lay.plane, "origin_mm": [_r(v) for v in lay.joint_mm],
                "e1": [_r(v) for v in e1], "e2": [_r(v) for v in e2], "normal": [_r(v) for v in out_normal],
                "links": {"l1": _r(lay.link_mm[0]), "l2": _r(lay.link_mm[1])},
                "bones_mm": [_r(v) for v in lay.bone_mm], "root_direction_deg": _r(lay.root_direction_deg),
                "bevel": lay.bevel, "shoulder_plate": lay.shoulder_plate}
        limbs_doc.append(limb)
        pid = lambda *k: "/".join((cf.name,) + k)  # noqa: E731
        modules = {ml.bone: ml for ml in lay.modules}
        bone_fits = list(cf.bones)
        moving_idx = [k for k, b in enumerate(bone_fits) if b.module is not None]
        # Links l1, l2 (laser plates from joint to joint, or to the end of the limb).
        for k, lname in enumerate(("l1", "l2")):
            bone = bone_fits[k]
            links.append({"id": pid(lname), "kind": "link", "limb": cf.name, "bone": bone.name,
                          "length_mm": _r(lay.link_mm[k]), "driven": bone.module is not None})
            if bone.module is None:
                # A fixed bone: its link is rigidly fixed to its parent at the bone's mean angle.
                joints.append({"kind": "rigid", "parent": "body" if k == 0 else pid("l1"), "child": pid(lname),
                               "offset_rad": _r(float(np.mean(bone.target[:-1])))})
        psi = math.radians(lay.root_direction_deg)
        # A fixed root bone: its link is a rigid plate on the body plate, and the next module is built on it
        # (its carrier layer), not on the body plate's layer.
        # (A limb with no moving bone at all is a rigid figure's limb: its root plate lies on the body plate too.)
        root_fixed = bone_fits[0].module is None
        z = T if root_fixed else 0.0  # running layer offset along out_normal
        hub_axle = None  # the previous module's pivot, when it carries R and this module's D
        for j, k in enumerate(moving_idx):
            bone = bone_fits[k]
            mod = bone.module
            ml = modules[bone.name]
            carrier = "body" if k == 0 else pid("l1")
            mname = f"m{k + 1}"
            r_gear = ml.gear_center_mm / 2
            # Bars as cut: hole centres to 0.01 mm; every position below uses the cut values.
            bars = tuple(round(v, 2) for v in ml.bars_mm)
            crank_l, rocker_l, ground_l, coupler_l = bars
            if k == 0:
                # On the body: J_1 at the origin, A and D along the root direction.
                ground_dir = psi + math.pi
                pos_j = (0.0, 0.0)
                pos_a = (ground_l * math.cos(psi), ground_l * math.sin(psi))
                pos_d = ((ground_l + ml.gear_center_mm) * math.cos(psi),
                         (ground_l + ml.gear_center_mm) * math.sin(psi))
            else:
                # On link 1 (frame: origin J_1, x along the link): D at J_1, A, then J_2.
                ground_dir = 0.0
                pos_d = (0.0, 0.0)
                pos_a = (ml.gear_center_mm, 0.0)
                pos_j = (ml.gear_center_mm + ground_l, 0.0)
                limb["links"]["l1"] = _r(pos_j[0])
            base = z
            # Layers: carrier plate, gears D and A, crank B, coupler H, rocker C, then the link plate fixed
            # to C. Crank and rocker sweep across each other, so they never share a layer. Layers that turn
            # against each other are a spacer washer apart (g); the rocker and the plate bonded to it touch.
            gear_z = [base + T + g, base + 2 * T + g]
            bar_z = [base + 2 * T + 2 * g, base + 3 * T + 2 * g]
            coupler_z = [base + 3 * T + 3 * g, base + 4 * T + 3 * g]
            rocker_z = [base + 4 * T + 4 * g, base + 5 * T + 4 * g]
            link_z = [base + 5 * T + 4 * g, base + 6 * T + 4 * g]
            ax_a, ax_j = pid(mname, "axle_A"), pid(mname, "pivot_J")
            chained = k == 0 and len(moving_idx) == 2  # belt Q_1 from D_1's axle to R_1 on J_1
            axle_d = _axle_for(catalog, [lay.chain_belt if chained else None, lay.drive if j == 0 else None])
            # Pivot J_1 is the hub of the next module: R_1 and D_2 are keyed to it, so it takes R_1's bore.
            axle_j = max(5.0, catalog.get(lay.chain_belt.driven).bore_mm) if chained else 5.0
            axles = [(ax_a, pos_a, 5.0), (ax_j, pos_j, axle_j)]
            if hub_axle is None:
                ax_d = pid(mname, "axle_D")
                axles.insert(0, (ax_d, pos_d, axle_d))
            else:
                # D_i turns with R_{i-1} on the parent's pivot: one rod, no second axle in the same hole.
                ax_d = hub_axle
            hub_axle = ax_j if chained else None
            for axle_id, pos, dia in axles:
                parts.append({"id": axle_id, "kind": "axle", "source": "catalog", "catalog_id": _axle_id(catalog, dia),
                              "diameter_mm": dia, "limb": cf.name, "module": mname, "carrier": carrier,
                              "axle": axle_id, "position_mm": [_r(pos[0]), _r(pos[1])],
                              "z_mm": [_r(base - 40.0), _r(link_z[1] + 6.0)]})
            cam = (cams or {}).get((cf.name, bone.name))
            lname = "l1" if k == 0 else "l2"
            if cam is not None and cam.chosen and cam.module is not None:
                cam_parts, cam_joints, cam_fit = _cam_module(
                    cam, catalog, pid, mname, lname, carrier, cf.name, s.gear_module_mm, T, W, g, base,
                    (ax_a, ax_j, ax_d), pos_j, limb["links"][lname], (pos_d, ground_dir))
                # Gears D and A of the cam module (its own tooth count) and A's axle where the plan puts it.
                a_at = next(q for q in cam_parts if q["id"] == pid(mname, "A"))["position_mm"]
                for q in parts:
                    if q["id"] == ax_a:
                        q["position_mm"] = list(a_at)
                link_z = next(q for q in cam_parts if q["id"] == pid(lname, "plate"))["z_mm"]
                parts += cam_parts
                joints += cam_joints
                limb.setdefault("cams", {})[bone.name] = cam_fit
            else:
                gear = {"kind": "spur_gear", "source": "laser", "teeth": ml.teeth, "module_mm": s.gear_module_mm,
                        "pitch_radius_mm": _r(r_gear), "thickness_mm": T, "limb": cf.name, "module": mname,
                        "carrier": carrier, "z_mm": [_r(gear_z[0]), _r(gear_z[1])]}
                parts.append({**gear, "id": pid(mname, "D"), "axle": ax_d, "position_mm": [_r(pos_d[0]), _r(pos_d[1])],
                              "fixed_to_axle": True})
                parts.append({**gear, "id": pid(mname, "A"), "axle": ax_a, "position_mm": [_r(pos_a[0]), _r(pos_a[1])],
                              "fixed_to_axle": True, "angle0_rad": _r(ground_dir + mod.theta0)})
                bar = {"source": "laser", "thickness_mm": T, "width_mm": 8.0, "limb": cf.name, "module": mname,
                       "carrier": carrier}
                parts.append({**bar, "id": pid(mname, "B"), "kind": "crank_bar", "length_mm": crank_l, "axle": ax_a,
                              "position_mm": [_r(pos_a[0]), _r(pos_a[1])], "z_mm": [_r(bar_z[0]), _r(bar_z[1])],
                              "angle0_rad": _r(ground_dir + mod.theta0)})
                parts.append({**bar, "id": pid(mname, "C"), "kind": "rocker_bar", "length_mm": rocker_l, "axle": ax_j,
                              "position_mm": [_r(pos_j[0]), _r(pos_j[1])], "z_mm": [_r(rocker_z[0]), _r(rocker_z[1])]})
                parts.append({**bar, "id": pid(mname, "H"), "kind": "coupler_bar", "length_mm": coupler_l,
                              "axle": None, "z_mm": [_r(coupler_z[0]), _r(coupler_z[1])]})
                parts.append({**bar, "id": pid(lname, "plate"), "kind": "link_plate", "link": pid(lname),
                              "length_mm": limb["links"][lname], "width_mm": W, "axle": ax_j, "carrier": pid(lname),
                              "position_mm": [0.0, 0.0], "z_mm": [_r(link_z[0]), _r(link_z[1])]})
                # Pins: the four-bar's two pivots (in crank B and rocker C, the coupler turning on them), and two
                # pins bonding rocker C to the link plate (both turn free on the pivot, which is the next
                # module's hub, so the pins are what fixes the link to the rocker).
                # A pivot pin spans two layers and the washer gap between them, standing equally proud of both by
                # at least a push-on retainer's thickness (less than the gap to the next layer); a bond's two pins
                # go through two touching layers.
                ret = fastener(catalog, "push_on_retainer", PIN_DIAMETER_MM)
                held = 2 * float(ret.length_mm) if ret is not None else 0.0
                pivot_pin, pivot_len = _pin_id(catalog, PIN_DIAMETER_MM, 2 * T + g + held, most=2 * T + 3 * g)
                bond_pin, bond_len = _pin_id(catalog, PIN_DIAMETER_MM, 2 * T, most=2 * T + 2 * g)
                pin_doc = {"kind": "pin", "source": "catalog", "diameter_mm": PIN_DIAMETER_MM,
                           "limb": cf.name, "module": mname, "carrier": carrier}
                proud = (pivot_len - (2 * T + g)) / 2
                parts.append({**pin_doc, "id": pid(mname, "pin_B"), "joins": [pid(mname, "B"), pid(mname, "H")],
                              "catalog_id": pivot_pin, "at_mm": [[crank_l, 0.0]], "fit": "pivot", "quantity": 1,
                              "z_mm": [_r(bar_z[0] - proud), _r(coupler_z[1] + proud)]})
                # C's pin reaches on into the link plate bonded on C (a hole there): that side is not free.
                parts.append({**pin_doc, "id": pid(mname, "pin_C"), "joins": [pid(mname, "C"), pid(mname, "H")],
                              "catalog_id": pivot_pin, "at_mm": [[rocker_l, 0.0]], "fit": "pivot", "quantity": 1,
                              "z_mm": [_r(coupler_z[0]), _r(coupler_z[0] + pivot_len)]})
                bond = _bond_at()
                proud = (bond_len - 2 * T) / 2
                parts.append({**pin_doc, "id": pid(mname, "bond"), "joins": [pid(mname, "C"), pid(lname, "plate")],
                              "catalog_id": bond_pin, "at_mm": bond, "fit": "bond", "quantity": 2,
                              "z_mm": [_r(rocker_z[0] - proud), _r(link_z[1] + proud)]})
                gear_ratio = 1.0
                # Kinematic edges of this module.
                joints.append({"kind": "mesh", "parent": pid(mname, "D"), "child": pid(mname, "A"), "carrier": carrier,
                               "ratio": -gear_ratio})
                joints.append({"kind": "fixed", "parent": pid(mname, "A"), "child": pid(mname, "B"), "offset_rad": 0.0})
                joints.append({"kind": "fourbar", "parent": pid(mname, "B"), "child": pid(mname, "C"),
                               "coupler": pid(mname, "H"), "carrier": carrier,
                               "ground_dir_rad": _r(ground_dir), "bars_mm": list(bars),
                               "branch": mod.branch})
                joints.append({"kind": "mount", "parent": pid(mname, "C"), "child": pid(lname),
                               "offset_rad": _r(mod.beta - ground_dir)})
            joints.append({"kind": "fixed", "parent": pid(lname), "child": pid(lname, "plate"), "offset_rad": 0.0})
            if j == 0:
                # The drive: crank -> (reverser) -> crank pulley -> belt -> drive pulley on D's axle.
                d = _as_built(catalog, lay.drive, _drive_span(lay, pos_d, layout.crank_mm, e1, e2))
                reverse = lay.plane == "sagittal" and crank_sense != -int(math.copysign(1, mod.turns))
                drive_z = [_r(base - 2 * 16.0 - 2.0 - g), _r(base - 16.0 - 2.0 - g)]
                parts.append({"id": pid("drive", "crank_pulley"), "kind": "pulley", "source": "catalog",
                              "catalog_id": d.driver, "teeth": d.driver_teeth, "limb": cf.name, "module": None,
                              "carrier": "body", "axle": "crank/shaft", "z_mm": drive_z})
                parts.append({"id": pid("drive", "pulley"), "kind": "pulley", "source": "catalog",
                              "catalog_id": d.driven, "teeth": d.driven_teeth, "limb": cf.name, "module": mname,
                              "carrier": carrier, "axle": ax_d, "position_mm": [_r(pos_d[0]), _r(pos_d[1])],
                              "z_mm": drive_z})
                parts.append({"id": pid("drive", "belt"), "kind": "belt", "source": "catalog", "catalog_id": d.belt,
                              "limb": cf.name, "module": None, "carrier": "body", "center_mm": _r(d.center_mm),
                              "slack_teeth": _r(d.slack_teeth), "pulleys": [pid("drive", "crank_pulley"),
                                                                            pid("drive", "pulley")],
                              "z_mm": drive_z})
                if lay.bevel:
                    # The mitre pair sits on the crank shaft; its output axle runs along the plane normal
                    # to the crank pulley in this plane. Both are placed once the planes are final.
                    out_axle = pid("drive", "axle")
                    bore = catalog.get(d.driver).bore_mm
                    parts.append({"id": out_axle, "kind": "axle", "source": "catalog",
                                  "catalog_id": _axle_id(catalog, bore), "diameter_mm": bore, "limb": cf.name,
                                  "module": None, "carrier": "body", "axle": out_axle})
                    parts.append({"id": pid("drive", "bevel_pair"), "kind": "bevel_pair", "source": "catalog",
                                  "catalog_id": lay.bevel, "quantity": 2, "limb": cf.name, "module": None,
                                  "carrier": "body", "axle": out_axle, "shaft": "crank/shaft"})
                    next(p for p in parts if p["id"] == pid("drive", "crank_pulley"))["axle"] = out_axle
                if reverse:
                    parts.append({"id": pid("drive", "reverser"), "kind": "spur_gear_pair", "source": "laser",
                                  "teeth": 20, "module_mm": s.gear_module_mm, "limb": cf.name, "module": None,
                                  "carrier": "body", "axle": "crank/shaft", "thickness_mm": T})
                # In plane coordinates the crank pulley turns crank_sense * c (sagittal limbs; a reverser
                # flips it); a bevel pair is mounted on the side that gives the sense the module needs.
                sign = crank_sense * (-1.0 if reverse else 1.0) if lay.plane == "sagittal" else \
                    -math.copysign(1.0, mod.turns)
                joints.append({"kind": "drive", "parent": "crank", "child": pid("drive", "crank_pulley"),
                               "ratio": sign, "bevel": bool(lay.bevel), "reverser": reverse})
                if lay.bevel:
                    # The shaft turns crank_sense * c about the body's +y; the output gear, whose axis is the
                    # plane normal (+x for a coronal plane, the in-plane positive sense), turns the same way
                    # with its partner on the -y side of the common apex and the other way with it on +y.
                    bevel = next(p for p in parts if p["id"] == pid("drive", "bevel_pair"))
                    bevel["shaft_side"] = -1 if sign == crank_sense else 1
                joints.append({"kind": "belt", "parent": pid("drive", "crank_pulley"), "child": pid("drive", "pulley"),
                               "belt": pid("drive", "belt"), "ratio": _r(d.driver_teeth / d.driven_teeth)})
                joints.append({"kind": "fixed", "parent": pid("drive", "pulley"), "child": pid(mname, "D"),
                               "offset_rad": 0.0})
            if k == 0 and len(moving_idx) == 2:
                # Belt Q_1 on the body: P_1 on D_1's axle to R_1 on J_1, R_1 fixed to D_2.
                q = _as_built(catalog, lay.chain_belt, ml.gear_center_mm + ground_l)
                pulley_z = [_r(base - 16.0 - g), _r(base - g)]
                parts.append({"id": pid(mname, "P"), "kind": "pulley", "source": "catalog", "catalog_id": q.driver,
                              "teeth": q.driver_teeth, "limb": cf.name, "module": mname, "carrier": carrier,
                              "axle": ax_d, "position_mm": [_r(pos_d[0]), _r(pos_d[1])], "z_mm": pulley_z})
                parts.append({"id": pid(mname, "R"), "kind": "pulley", "source": "catalog", "catalog_id": q.driven,
                              "teeth": q.driven_teeth, "limb": cf.name, "module": mname, "carrier": carrier,
                              "axle": ax_j, "position_mm": [_r(pos_j[0]), _r(pos_j[1])], "z_mm": pulley_z,
                              "fixed_to_axle": True})
                parts.append({"id": pid(mname, "Q"), "kind": "belt", "source": "catalog", "catalog_id": q.belt,
                              "limb": cf.name, "module": mname, "carrier": carrier, "center_mm": _r(q.center_mm),
                              "slack_teeth": _r(q.slack_teeth), "pulleys": [pid(mname, "P"), pid(mname, "R")],
                              "z_mm": pulley_z})
                joints.append({"kind": "fixed", "parent": pid(mname, "D"), "child": pid(mname, "P"), "offset_rad": 0.0})
                joints.append({"kind": "belt", "parent": pid(mname, "P"), "child": pid(mname, "R"),
                               "belt": pid(mname, "Q"), "ratio": _r(q.driver_teeth / q.driven_teeth)})
                joints.append({"kind": "fixed", "parent": pid(mname, "R"), "child": pid(f"m{moving_idx[1] + 1}", "D"),
                               "offset_rad": 0.0})
            # The next module's carrier is this module's link plate: its layers start on that plate.
            z = link_z[0]
        if moving_idx or root_fixed:
            z += T  # past the last link plate (or the fixed root plate, when no module is built on it)
        for k, lname in enumerate(("l1", "l2")):
            if not any(p["id"] == pid(lname, "plate") for p in parts):
                on_body = root_fixed and k == 0  # the fixed root plate: on the layer its module sits on
                at = T if on_body else z
                parts.append({"id": pid(lname, "plate"), "kind": "link_plate", "link": pid(lname), "source": "laser",
                              "thickness_mm": T, "width_mm": W, "length_mm": _r(limb["links"][lname]),
                              "limb": cf.name, "module": None, "carrier": pid(lname), "axle": None,
                              "position_mm": [0.0, 0.0], "z_mm": [_r(at), _r(at + T)]})
                joints.append({"kind": "fixed", "parent": pid(lname), "child": pid(lname, "plate"),
                               "offset_rad": 0.0})
                if not on_body:
                    z += T
        parts += _rigid_bonds(parts, joints, cf.name, T, catalog, g)
        limb["modules"] = [f"m{k + 1}" for k in moving_idx]
        limb["fit"] = {b.name: (None if b.module is None else {
            "b": _r(b.module.b), "c": _r(b.module.c), "g": _r(b.module.g), "h": _r(b.module.h),
            "branch": b.module.branch, "theta0": _r(b.module.theta0), "beta": _r(b.module.beta),
            "turns": b.module.turns}) for b in bone_fits}
    doc = {
        "name": name,
        "sheet": {"catalog_id": sheet.id, "thickness_mm": T, "material": sheet.material},
        "gear_module_mm": s.gear_module_mm,
        "cycle": {"period_s": _r(fit.period_s), "samples": fit.samples, "crank_turns": 1},
        "crank": crank,
        "limbs": limbs_doc,
        "links": links,
        "parts": parts,
        "joints": joints,
        "layout": {"scale_mm": _r(layout.scale_mm), "status": layout.status.value,
                   "energy": {k: _r(v) for k, v in layout.energy.items()},
                   "variables": layout.variables, "binaries": layout.binaries, "constraints": layout.constraints,
                   "clearance_mm": s.clearance_mm},
    }
    mech = Mechanism.from_json(_canonical(doc))
    # Spread the limb planes so that no two limbs' layer stacks overlap: legs just clear of the midline,
    # each arm just clear of the leg on its side (mocap hips and shoulders are closer than the stacks are
    # thick). Positions in a plane do not change, so the motion and the belts do not either.
    mech = _spread_planes(mech, gap=2 * s.clearance_mm)
    mech = _place_bevel_limbs(mech, catalog, gap=2 * s.clearance_mm)
    # Axles cut to their stacks first (other axles are obstacles where the stops go), then once more to reach
    # through the stops.
    mech = _fit_axles(mech, T)
    mech = _seat_rocker_pins(mech)
    mech = _retain(mech, catalog, g)
    mech = _retain_couplers(mech, catalog)
    mech = _fit_axles(mech, T)
    # Each belt on the body gets an idler in a slot (a longer belt); its stud's nuts reach below the stack, so
    # the planes are spread again where that brings two stacks too close.
    from solver.mechanism.tension import hold_crank_shaft, tension_belts

    mech = tension_belts(mech, catalog)
    mech = _spread_planes(mech, gap=2 * s.clearance_mm, bearings=True)
    mech = _place_bevel_limbs(mech, catalog, gap=2 * s.clearance_mm)
    mech = _fit_axles(mech, T)  # a mitre pair moved with its plane: its output axle follows
    # The crank shaft is held along its axis by a collar on each face of one body plate.
    mech = hold_crank_shaft(mech, catalog)
    # Those collars are the legs' too: a plane that must clear all the legs sweep (a transverse arm's, above
    # them) is placed once more.
    placed = _place_bevel_limbs(mech, catalog, gap=2 * s.clearance_mm)
    if placed != mech:
        mech = _fit_axles(placed, T)
    # What is in memory is exactly what mechanism.json holds (rounded as written).
    return Mechanism.from_json(mech.to_json())


def _stack_extent(mech: Mechanism, limb: str) -> tuple[float, float]:
    """Lowest and highest layer of a limb's stack along its plane normal, mm (the body plate at 0 included)."""
    zs = [z for p in mech.parts if p.limb == limb and p.z_mm is not None for z in p.z_mm]
    return min(zs + [0.0]), max(zs + [0.0])


# The frame's bearing plates lie this far beyond a limb's stack (cadgen.frame); two legs' meet at the midline.
BEARING_GAP_MM = 2.0


def bearing_gap(mech: Mechanism) -> float:
    """How far beyond a limb's stack its bearing plate lies: :data:`BEARING_GAP_MM`, or the clearance if more."""
    return max(BEARING_GAP_MM, float(mech.layout.clearance_mm))
# A mitre bracket lies this far beyond the output gear's hub: a spacer washer between them (and the placement's
# gap between its collar and the limb's stack).
BRACKET_GAP_MM = 1.0


def bracket_z(gear, shaft_z: float) -> float:  # noqa: ANN001 - a catalogue bevel gear
    """Where a mitre bracket's near face lies along the limb's normal: past the output gear's back face and its
    hub (the set screw's), with a spacer washer between."""
    return float(shaft_z) + gear.pitch_diameter_mm / 2 + gear.hub_length_mm + BRACKET_GAP_MM


def bracket_collar(catalog: Catalog, d: float):  # noqa: ANN001, ANN201
    """The collar that holds a mitre pair's output axle against its bracket's far face."""
    return next((c for c in catalog.collars if abs(c.bore_mm - d) < 1e-9), None)


def _spread_planes(mech: Mechanism, gap: float, bearings: bool = False) -> Mechanism:
    """Move sagittal limb planes outward along their normals until their layer stacks clear (and, with
    ``bearings``, until the legs' stacks leave room at the midline for their bearing plates, which meet there)."""
    extent = {lb.name: _stack_extent(mech, lb.name) for lb in mech.limbs}
    names = {lb.name for lb in mech.limbs}
    room = bearing_gap(mech) + float(mech.sheet.thickness_mm) if bearings else 0.0
    for side in ("left", "right"):
        inner_limit = gap / 2 + room  # distance from the midline that the next stack must clear
        for kind in ("leg", "arm"):
            if f"{side}_{kind}" not in names:
                continue
            lb = mech.limb(f"{side}_{kind}")
            if lb.plane != "sagittal":
                continue
            lo, hi = extent[lb.name]
            o = lb.origin_mm
            dist = abs(o[1])  # the plane's distance from the midline
            shift = max(0.0, inner_limit - (dist + lo))
            sign = 1.0 if o[1] >= 0 else -1.0
            y = _r(o[1] + sign * shift)
            # Spread again after the stacks grew: the moves add up.
            mech = mech.replace_limb(replace(lb, origin_mm=(o[0], y, o[2]), spread_mm=_r((lb.spread_mm or 0.0) + shift)))
            inner_limit = abs(y) + hi + gap
    return mech


def _swept_discs(mech: Mechanism, catalog: Catalog, limb: Limb, poses: Any) -> list[tuple[np.ndarray, float]]:
    """Where a limb's parts go over the sampled crank turn: (in-plane points (n, 2), radius) discs.

    Each part counts as a disc around its axle (gears to the tooth tip, pulleys to the flange, bars their
    length from the pivot, plates along their link), so the bound is a little generous, never short.
    """
    pts = []
    for p in mech.parts_of(Part, limb.name):
        c = poses.part_center.get(p.id)
        if isinstance(p, LinkPlate):
            a = poses.link_angle[p.link]
            start = poses.link_origin[p.link]
            end = start + float(p.length_mm) * np.stack([np.cos(a), np.sin(a)], axis=1)
            pts += [(start, p.width_mm / 2), (end, p.width_mm / 2)]
        elif isinstance(p, CouplerBar):
            ends = poses.coupler_ends[p.id]
            pts += [(ends[:, 0], p.width_mm / 2), (ends[:, 1], p.width_mm / 2)]
        elif c is None:
            continue
        elif isinstance(p, SpurGear):
            pts.append((c, p.pitch_radius_mm + p.module_mm))
        elif isinstance(p, Pulley):
            pts.append((c, catalog.get(p.catalog_id).pitch_radius_mm + 4.0))
        elif isinstance(p, (CrankBar, RockerBar)):
            pts.append((c, p.length_mm + p.width_mm / 2))
        else:
            pts.append((c, getattr(p, "diameter_mm", 10.0) / 2))
    return pts


def _sweep_poses(mech: Mechanism) -> Any:
    """The poses the sweeps are taken at (in-plane: moving a plane changes none of them)."""
    return simulate(mech, np.linspace(0.0, 2 * np.pi, 73))


def _sagittal_sweep(mech: Mechanism, catalog: Catalog, poses: Any = None) -> tuple[float, float, float]:
    """How far forward (body x, mm) any sagittal limb's parts reach over a crank turn, how far out (|y|) and
    how high (body z), from :func:`_swept_discs` and the body plate's margin round its holes."""
    poses = _sweep_poses(mech) if poses is None else poses
    reach, outer, top = -math.inf, 0.0, -math.inf
    for lb in mech.limbs:
        if lb.plane != "sagittal":
            continue
        o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
        # |y| of a layer is affine in its height z, so the stack's farthest point is at one of its ends.
        outer = max(outer, *(abs(o[1] + nrm[1] * z) for z in _stack_extent(mech, lb.name)))
        for uv, r in _swept_discs(mech, catalog, lb, poses):
            x = o[0] + uv[:, 0] * e1[0] + uv[:, 1] * e2[0]
            z = o[2] + uv[:, 0] * e1[2] + uv[:, 1] * e2[2]
            reach = max(reach, float(np.max(x)) + r + 8.0)  # + the body plate's margin round its holes
            top = max(top, float(np.max(z)) + r + 8.0)
    return reach, outer, top


def _plan_overlap(mech: Mechanism, catalog: Catalog, a: Limb, b: Limb, margin: float, poses: Any = None) -> bool:
    """True when two limbs in parallel planes sweep over each other's ground (their planes' common axes: the
    body axes other than the one along ``a``'s normal)."""
    poses = _sweep_poses(mech) if poses is None else poses
    keep = [k for k in range(3) if k != int(np.argmax(np.abs(np.asarray(a.normal, dtype=float))))]

    def swept(lb: Limb) -> list[tuple[np.ndarray, float]]:
        o, e1, e2 = (np.asarray(v, dtype=float)[keep] for v in (lb.origin_mm, lb.e1, lb.e2))
        return [(o + uv[:, :1] * e1 + uv[:, 1:2] * e2, r) for uv, r in _swept_discs(mech, catalog, lb, poses)]

    for pa, ra in swept(a):
        for pb, rb in swept(b):
            if np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)) < ra + rb + margin:
                return True
    return False


def _place_bevel_limbs(mech: Mechanism, catalog: Catalog, gap: float) -> Mechanism:
    """Place the coronal and transverse limbs (driven through a mitre pair) clear of the sagittal ones.

    A coronal limb swings across the body's width, so its stack goes in front of everything the sagittal
    limbs sweep; a transverse limb swings round the vertical, so its stack goes above everything they
    sweep (an arm raised sideways at the shoulder is there already); two limbs in one plane that sweep over
    each other's ground are stacked the same way, the second beyond the first. Its joint then moves out sideways
    until the output axle, which runs from the crank shaft to the plane (forward, or up) past the legs,
    and its mitre pair clear the sagittal stacks. Moving a plane (or a joint within its plane) changes no
    motion and no belt: the crank's trace moves with the joint.
    """
    from solver.layout import crank_trace

    bevel_limbs = [lb for lb in mech.limbs if lb.plane in ("coronal", "transverse") and lb.bevel]
    if not bevel_limbs:
        return mech
    poses = _sweep_poses(mech)
    reach, outer, top = _sagittal_sweep(mech, catalog, poses)
    crank_mm = np.asarray(mech.crank.position_mm, dtype=float)
    placed: list[Limb] = []
    for lb in bevel_limbs:
        # A limb with no moving bone has no drive (no mitre pair): only its stack is placed.
        bevel = next(mech.parts_of(BevelPair, lb.name), None)
        g = catalog.get(bevel.catalog_id) if bevel is not None else None
        r = g.pitch_diameter_mm / 2 if g is not None else 0.0
        # The stack without the mitre pair and its output axle, which reach back to the crank shaft once placed.
        lo = min([float(z) for p in mech.parts if p.limb == lb.name and p.z_mm is not None
                  and not isinstance(p, BevelPair) and (bevel is None or p.id != bevel.axle) for z in p.z_mm] + [0.0])
        o = list(lb.origin_mm)
        changes: dict[str, Any] = {}
        side = 1.0 if o[1] >= 0 else -1.0
        need = outer + gap + (g.outer_diameter_mm / 2 + g.face_width_mm if g is not None else 0.0)
        if abs(o[1]) < need - 1e-9:
            changes["lateral_spread_mm"] = _r((lb.lateral_spread_mm or 0.0) + need - abs(o[1]))
            o[1] = _r(side * need)
        axis, bound = (0, reach) if lb.plane == "coronal" else (2, top)  # along the plane's normal (+x, +z)
        # Two arms swinging round the vertical at one height meet in front of the chest, and two swinging across
        # the body meet overhead where their hands cross: a limb whose ground one placed before in its plane
        # sweeps goes beyond that one's stack (above it, or in front).
        here = replace(lb, origin_mm=tuple(o))
        for other in placed:
            if other.plane == lb.plane and _plan_overlap(mech, catalog, here, other, gap, poses):
                bound = max(bound, float(other.origin_mm[axis]) + _stack_extent(mech, other.name)[1])
        if lb.plane == "transverse":
            # Room between the mitre pair's output gear and the stack for the bracket that holds the output
            # axle just above the gear (a plate on the limb's posts, cadgen.frame): a sheet and a gap each side.
            # The collar on the bracket's far face holds the output axle along its length (with the gear's hub
            # and a washer on the near face), the clearance off the stack.
            if bevel is not None:
                collar = bracket_collar(catalog, float(mech.part(bevel.axle).diameter_mm))
                bound = max(bound, bracket_z(g, float(crank_mm[2])) + float(mech.sheet.thickness_mm)
                            + (float(collar.width_mm) + mech.layout.clearance_mm if collar is not None else 0.0))
        if bound + gap > o[axis] + lo + 1e-9:
            changes["spread_mm"] = _r((lb.spread_mm or 0.0) + bound + gap - (o[axis] + lo))
            o[axis] = _r(bound + gap - lo)
        lb = replace(lb, origin_mm=tuple(o), **changes)
        mech = mech.replace_limb(lb)
        placed.append(lb)
        if bevel is None:
            continue
        # The mitre pair's output gear faces the plane; its partner on the shaft is a pitch radius behind.
        e1, e2 = np.asarray(lb.e1, dtype=float), np.asarray(lb.e2, dtype=float)
        joint = np.asarray(o, dtype=float)
        d = crank_trace(lb.plane, joint, crank_mm) - joint
        uv = (_r(float(d @ e1)), _r(float(d @ e2)))
        z_shaft = float((crank_mm - joint) @ np.asarray(lb.normal, dtype=float))  # the shaft's height in the stack
        mech = mech.replace_part(replace(bevel, position_mm=uv, shaft_z_mm=_r(z_shaft),
                                         z_mm=(_r(z_shaft + r - g.face_width_mm), _r(z_shaft + r + g.hub_length_mm))))
        mech = mech.replace_part(replace(mech.part(bevel.axle), position_mm=uv))
    return mech


def clearance_error(clearance: float, gap: float) -> str:
    """Why a clearance is more than the layers along an axle can keep (they are a spacer washer apart)."""
    return (f"a clearance of {clearance:g} mm is more than the {gap:g} mm spacer washers keep between layers that "
            f"turn against each other; ask for at most {gap:g} mm, or give a catalogue whose spacer washers "
            f"(fasteners.csv) are at least {clearance:g} mm thick")


def layer_gap(catalog: Catalog) -> float:
    """The gap between layers that turn against each other: the catalogue's spacer washers' thickness (0 when
    it has none: parts then sit face to face, as a catalogue without spacers asks)."""
    spacers = [f for f in catalog.fasteners if f.kind == "spacer_washer"]
    if not spacers:
        return 0.0
    thick = {f.length_mm for f in spacers}
    if len(thick) > 1:
        raise DesignError("the spacer washers must all be one thickness (the layer gap); the catalogue has "
                          + ", ".join(f"{t:g}" for t in sorted(thick)) + " mm", file="fasteners.csv",
                          field="length_mm")
    return float(thick.pop())


# Along a limb's normal what stands proud in a layer gap (an axle's end with its stop, a pin's end) keeps this
# much from a part sweeping over it (the layer gap is one washer: the clearance is kept in the plane).
AXIAL_CLEARANCE_MM = 0.5
RETAIN_SAMPLES = 72  # crank angles at which a collar's place is tested against the parts sweeping past it
STILL_CLEARANCE_MM = 0.2  # a collar beside a part fixed relative to its axle's plate: only a gap
SLEEVE_CLEARANCE_MM = 0.5  # and a sleeve (the bare axle it covers came this close before: 1 mm more than the rod)


def _retain(mech: Mechanism, catalog: Catalog, gap: float) -> Mechanism:
    """Spacers between the parts on every module axle, and a collar at each end of its stack where it fits.

    Along an axle the parts (and the plate it stands in) are sorted by height. Two that are one layer gap apart
    get a spacer washer between them; further apart (a rocker above its pivot's plate, a pulley below it), a
    sleeve of tube stock; two parts both held by set screws need nothing. Each end of the stack is then held
    by a collar (over a spacer washer when the part it rests on turns against the axle) unless that part holds
    itself (a set-screw pulley). A collar goes only where no part of the limb passes within
    the mechanism's clearance (``layout.clearance_mm``) of it over a crank turn (a coupler sweeps over its crank's axle end); where it
    cannot, a part keyed to the axle is glued on it instead, and a free part is left unheld (the assembly
    check reports it).
    """
    T = float(mech.sheet.thickness_mm)
    poses = simulate(mech, 2 * math.pi * np.arange(RETAIN_SAMPLES) / RETAIN_SAMPLES)
    plate_z = {p.link: p.z_mm for p in mech.parts_of(LinkPlate)}
    on_body = {j.child for j in mech.joints_of(Rigid) if j.parent == "body"}  # fixed root links
    added: list[Part] = []
    glued: set[str] = set()
    ends_on: dict[str, list[str]] = {}
    eps = 1e-6
    for ax in mech.parts_of(Axle):
        if ax.limb is None or ax.module is None or ax.position_mm is None or ax.z_mm is None:
            continue
        d = float(ax.diameter_mm)
        washer = fastener(catalog, "spacer_washer", d) if gap > 0 else None
        # The thinnest tube that slides on the axle: a sleeve reaches into layers other parts sweep past.
        tube = sleeve_tube(catalog, d)
        collar = next((c for c in catalog.collars if abs(c.bore_mm - d) < 1e-9), None)
        retainer = fastener(catalog, "push_on_retainer", d)
        common = {"limb": ax.limb, "module": ax.module, "carrier": ax.carrier, "axle": ax.id,
                  "position_mm": ax.position_mm}
        plates = [(None, tuple(plate_z.get(ax.carrier, (0.0, T)) if ax.carrier != "body" else (0.0, T)))]
        if ax.carrier in on_body:
            # On a fixed root link, which lies on the body plate: through the body plate under it too (at the
            # joint and at every other axle: a stop below the link plate would be inside the body plate).
            plates.append((None, (0.0, T)))
        items = sorted([(q, tuple(q.z_mm)) for q in mech.on_axle(ax.id) if q.z_mm is not None and q.id != ax.id]
                       + plates, key=lambda it: it[1][0])
        own = (ax.id,) + tuple(p.id for p, _ in items if p is not None)
        turning = any(turns_with_axle(p) for p, _ in items if p is not None)
        n_sp = 0
        for (a, za), (b, zb) in itertools.pairwise(items):
            room = zb[0] - za[1]
            if room < eps or (a is not None and b is not None and holds_place(a) and holds_place(b)):
                continue
            n_sp += 1
            if washer is not None and abs(room - gap) < eps:
                added.append(Spacer(id=f"{ax.id}/spacer{n_sp}", catalog_id=washer.id, diameter_mm=d,
                                    outer_mm=washer.head_diameter_mm, z_mm=(za[1], zb[0]), **common))
            elif tube is not None and _clear(mech, catalog, poses, ax, (za[1], zb[0]),
                                             float(tube.diameter_mm) / 2 + SLEEVE_CLEARANCE_MM, own) is None:
                added.append(Spacer(id=f"{ax.id}/sleeve{n_sp}", catalog_id=tube.id, diameter_mm=d,
                                    outer_mm=tube.diameter_mm, z_mm=(za[1], zb[0]), **common))
        # A collar where it has room; else a push-on retaining washer (under a millimetre thick: it fits
        # where a coupler sweeps a layer away); else glue.
        stops = [(c.id, float(c.width_mm), float(c.outer_diameter_mm) / 2) for c in (collar,) if c is not None]
        stops += [(f.id, float(f.length_mm), float(f.head_diameter_mm) / 2) for f in (retainer,) if f is not None]
        for end, (q, zq) in (("bottom", items[0]), ("top", items[-1])):
            if q is not None and holds_place(q):
                continue
            under = 0.0 if (q is not None and turns_with_axle(q)) or washer is None else gap
            for cid, w, r in stops:
                zc = (zq[1] + under, zq[1] + under + w) if end == "top" else (zq[0] - under - w, zq[0] - under)
                # The stop and its washer, and the axial clearance beyond them: a pin's end standing proud into
                # the same layer gap from the part sweeping over it (a crank pin over gear D's axle) blocks it.
                zr = (zq[1], zc[1] + AXIAL_CLEARANCE_MM) if end == "top" else (zc[0] - AXIAL_CLEARANCE_MM, zq[0])
                if _clear(mech, catalog, poses, ax, zr, r + mech.layout.clearance_mm, own) is None:
                    added.append(Collar(id=f"{ax.id}/collar_{end}", catalog_id=cid, quantity=1, z_mm=zc, **common))
                    if under > 0:
                        wz = (zq[1], zq[1] + under) if end == "top" else (zq[0] - under, zq[0])
                        added.append(Spacer(id=f"{ax.id}/spacer_{end}", catalog_id=washer.id, diameter_mm=d,
                                            outer_mm=washer.head_diameter_mm, z_mm=wz, **common))
                    break
            else:
                cap = _cap(mech, catalog, poses, ax, zq[0] if end == "bottom" else zq[1], end == "bottom", own)
                if cap is not None:
                    ends_on.setdefault(ax.id, []).append(cap)
                elif q is not None and turns_with_axle(q):
                    glued.add(q.id)
                elif q is None and not turning:
                    glued.add(ax.id)  # a pivot nothing turns with: glued into the plate it stands in
    mech = mech.replace(parts=tuple(replace(p, glued=True) if p.id in glued else p for p in mech.parts)
                        + tuple(sorted(added, key=lambda p: p.id)))
    for aid, caps in ends_on.items():
        mech = mech.replace_part(replace(mech.part(aid), ends_on=tuple(caps)))
    return mech


def _retain_couplers(mech: Mechanism, catalog: Catalog) -> Mechanism:
    """A push-on retaining washer on the free end of each coupler's crank pin, pressed on against the coupler:
    the pin is glued in the crank bar, the coupler turns on it between the crank and the washer, and held at
    that end the coupler cannot slide off either of its pins (they are parallel). Where the washer would come
    within the mechanism's clearance (``layout.clearance_mm``) of a part passing over it at some sampled angle, or the pin does not
    reach through it, there is none (the check reports the coupler loose)."""
    poses = simulate(mech, 2 * math.pi * np.arange(RETAIN_SAMPLES) / RETAIN_SAMPLES)
    added: list[Part] = []
    for pin in mech.parts_of(Pin):
        if pin.fit != "pivot" or pin.z_mm is None or not isinstance(mech.get_part(pin.joins[1]), CouplerBar):
            continue
        src, cup = mech.part(pin.joins[0]), mech.part(pin.joins[1])
        if not isinstance(src, CrankBar):
            continue
        ret = fastener(catalog, "push_on_retainer", float(pin.diameter_mm))
        if ret is None:
            continue
        above = float(cup.z_mm[0]) >= float(src.z_mm[1]) - 1e-9  # the coupler's far face from the crank
        face = float(cup.z_mm[1]) if above else float(cup.z_mm[0])
        zr = (face, face + ret.length_mm) if above else (face - ret.length_mm, face)
        reach = (zr[0], zr[1] + AXIAL_CLEARANCE_MM) if above else (zr[0] - AXIAL_CLEARANCE_MM, zr[1])
        if (above and float(pin.z_mm[1]) < zr[1] - 1e-9) or (not above and float(pin.z_mm[0]) > zr[0] + 1e-9):
            continue  # the pin ends inside the washer
        x, y = pin.at_mm[0]
        if _blocked(mech, catalog, poses, pin.limb, pin_track(poses, mech, pin), reach,
                    ret.head_diameter_mm / 2 + mech.layout.clearance_mm,
                    {pin.id, cup.id, src.id}):
            continue
        added.append(Collar(id=f"{pin.id}/retainer", limb=pin.limb, module=pin.module, carrier=pin.carrier,
                            catalog_id=ret.id, axle=pin.id, position_mm=(float(x), float(y)),
                            z_mm=(_r(zr[0]), _r(zr[1])), quantity=1))
    return mech.replace(parts=mech.parts + tuple(added))


def _blocked(mech: Mechanism, catalog: Catalog, poses, limb: str, track: np.ndarray,  # noqa: ANN001
             zr: tuple[float, float], radius: float, own: set[str],
             still: Callable[[Part], float | None] | None = None) -> str | None:
    """The first part of the limb reaching heights ``zr`` that comes within ``radius`` of a point moving along
    ``track`` (n, 2) at some sampled angle, or None. ``still`` gives the distance to a part :func:`_distance`
    does not model (one standing still on the body), or None."""
    for p in mech.parts:
        if p.limb != limb or p.id in own or not reaches(catalog, p, zr):
            continue
        dist = _distance(mech, catalog, poses, p, track)
        if dist is None and still is not None:
            dist = still(p)
        if dist is not None and float(np.min(dist)) < radius:
            return p.id
    return None


def reaches(catalog: Catalog, p: Part, zr: tuple[float, float]) -> bool:
    """Whether part ``p`` reaches into heights ``zr`` along its limb's normal (a belt: its band on its pulleys'
    teeth, as the CAD draws it)."""
    if p.z_mm is None:
        return False
    z0, z1 = float(p.z_mm[0]), float(p.z_mm[1])
    if isinstance(p, Belt):
        z0 += 2.0
        z1 = z0 + catalog.get(p.catalog_id).width_mm
    return z1 > min(zr) + 1e-6 and z0 < max(zr) - 1e-6


def fastener(catalog: Catalog, kind: str, d: float):  # noqa: ANN201
    """The catalogue's first fastener of this kind for a shaft (or thread) of diameter ``d``, or None."""
    return next((f for f in catalog.fasteners if f.kind == kind and abs(f.diameter_mm - d) < 1e-9), None)


def sleeve_tube(catalog: Catalog, d: float):  # noqa: ANN201
    """The thinnest tube stock that slides on a rod of diameter ``d`` (its bore at most 0.5 mm over), or None."""
    return min((a for a in catalog.axles if a.profile == "tube" and a.bore_mm is not None
                and d < a.bore_mm <= d + 0.5), key=lambda a: a.diameter_mm, default=None)


# A rod in a bushing leans by its bore's clearance over the sleeve's length; at most this much (a 5 mm rod in
# catalogue tube 0.1 mm over: a sleeve at least 5.7 mm long). Two 3 mm plates 15 mm apart with 0.2 mm holes
# let it lean 0.76 deg; a 1 mm washer-side sleeve in one plate (4 mm) 1.4 deg.
MAX_BUSHING_TILT_DEG = 1.0


def bushing_tilt_deg(tube: Any, d: float, length_mm: float) -> float:
    """How far a rod of diameter ``d`` can lean in a sleeve of ``tube`` stock ``length_mm`` long (or in a ball
    bearing, ``tube`` its catalogue record), in degrees."""
    if length_mm <= 0:
        return 90.0
    if isinstance(tube, Bearing):
        return BALL_BEARING_TILT_DEG
    return math.degrees(math.atan2(float(tube.bore_mm) - d, length_mm))


# A ball bearing holds its rod square but for its internal clearance: a shielded miniature bearing's rings tilt
# some 0.1-0.25 deg against each other before the balls bind.
BALL_BEARING_TILT_DEG = 0.25


def ball_bearing(catalog: Catalog, d: float):  # noqa: ANN201
    """The catalogue's narrowest ball bearing for a rod of diameter ``d``, or None."""
    return min((b for b in catalog.bearings if abs(b.bore_mm - d) < 1e-9), key=lambda b: b.width_mm, default=None)


def min_bushing_mm(tube: Any, d: float) -> float:
    """The shortest sleeve of ``tube`` stock in which a rod of diameter ``d`` leans no more than
    ``MAX_BUSHING_TILT_DEG``."""
    return (float(tube.bore_mm) - d) / math.tan(math.radians(MAX_BUSHING_TILT_DEG))


def pin_track(poses, mech: Mechanism, pin: Pin, k: int = 0) -> np.ndarray:  # noqa: ANN001
    """Where a pin's ``k``-th centre is in its limb's plane at each sampled angle (n, 2): it rides in the frame
    of the first part it joins."""
    src = mech.part(pin.joins[0])
    o, a = frame_origin(poses, src), frame_angle(poses, src)
    x, y = pin.at_mm[k]
    return o + np.stack([np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y], axis=1)


def _cap(mech: Mechanism, catalog: Catalog, poses, ax: Axle, z: float, below: bool,  # noqa: ANN001
         own: tuple[str, ...]) -> str | None:
    """A part that keeps its place relative to the axle and lies against the axle's end at height ``z`` (below
    it or above it), that covers the rod's end or is a rocker that can grow to cover it (the CAD adds a boss,
    which must clear every other part of the layer): the end bears on it. None when there is none."""
    c = poses.part_center[ax.id]
    r = float(ax.diameter_mm) / 2
    for p in mech.parts:
        if p.limb != ax.limb or p.z_mm is None or p.id == ax.id or p.axle == ax.id:
            continue
        face = float(p.z_mm[1]) if below else float(p.z_mm[0])
        if abs(face - z) > 1e-6:
            continue
        dist = _distance(mech, catalog, poses, p, c)
        if dist is None or float(dist.max() - dist.min()) > 1e-6:
            continue
        if float(dist.max()) < -(r + 0.5):
            return p.id
        # Growing the rocker may reach round the pins set in it (they stay in their holes).
        mine = tuple(q.id for q in mech.parts_of(Pin, p.limb) if p.id in q.joins)
        if isinstance(p, RockerBar) and _clear(mech, catalog, poses, ax, tuple(p.z_mm), r + CAP_MM + mech.layout.clearance_mm,
                                               own + (p.id,) + mine) is None:
            return p.id
    return None


CAP_MM = 1.5  # a rocker grown to cover a rod's end reaches this far past the rod


def _seat_rocker_pins(mech: Mechanism) -> Mechanism:
    """A rocker's pivot pin reaches on into the link plate bonded on the rocker, except where that would put its
    hole within reach of another hole of the plate (an axle's, a bond pin's): then it stands proud below the
    coupler instead."""
    poses = simulate(mech, np.zeros(1))
    bonded = {b.joins[0]: mech.part(b.joins[1]) for b in mech.parts_of(Pin)
              if b.fit == "bond" and isinstance(mech.get_part(b.joins[0]), RockerBar)}
    for pin in list(mech.parts_of(Pin)):
        plate = bonded.get(pin.joins[0])
        if pin.fit != "pivot" or plate is None or not isinstance(plate, LinkPlate) or pin.z_mm is None:
            continue
        into = float(pin.z_mm[1]) - float(plate.z_mm[0])
        if into <= 1e-9:
            continue
        src = mech.part(pin.joins[0])
        axles = [(np.zeros(2), float(mech.part(plate.axle).diameter_mm))] if plate.axle else []
        axles += [(np.asarray(q.position_mm, dtype=float), float(q.diameter_mm)) for q in mech.parts_of(Axle, plate.limb)
                  if q.carrier == plate.link and q.position_mm is not None]
        bond = next(b for b in mech.parts_of(Pin) if b.fit == "bond" and b.joins[0] == src.id)
        axles += [(np.asarray(xy), float(bond.diameter_mm)) for xy in to_frame(poses, src, plate, bond.at_mm)]
        ats = np.asarray(to_frame(poses, src, plate, pin.at_mm))
        below = replace(pin, z_mm=(_r(pin.z_mm[0] - into), _r(pin.z_mm[1] - into)))  # proud below the coupler
        # Holes are cut a little over size (fabrication clearance): half a millimetre more than the wood.
        if any(np.linalg.norm(at - c) < (d + pin.diameter_mm) / 2 + WOOD_MM + 0.5 for at in ats for c, d in axles):
            mech = mech.replace_part(below)
            continue
        # Under the plate or near its edge: a hole for it there (the plate grows a boss round it). Well clear of
        # the plate (its outline is the hull of its hub round the bond pins and its far end, as wide as the
        # widest plate cadgen cuts), it stands in the open; in between, below the coupler.
        boss = (pin.diameter_mm + 0.4) / 2 + WOOD_MM
        hub = BOND_PIN_RADIUS_MM + boss
        ends = np.zeros((len(ats), 2)), np.tile([float(plate.length_mm), 0.0], (len(ats), 1))
        gap = float(_capsule_distance(ats, *ends, hub, float(plate.width_mm) / 2 + 2.0).min())
        if gap < boss + 0.5:
            mech = mech.replace_part(replace(pin, reaches=plate.id))
        elif gap < boss + OPEN_MM:
            mech = mech.replace_part(below)
    return mech


OPEN_MM = 4.0  # a rocker's pin this far outside its plate's outline (as estimated) stands up in the open


def _clear(mech: Mechanism, catalog: Catalog, poses, ax: Axle, zr: tuple[float, float],  # noqa: ANN001
           radius: float, own: tuple[str, ...]) -> str | None:
    """The first part of the limb that comes within ``radius`` of ``ax`` over heights ``zr`` at some sampled
    crank angle, or None when the disc keeps clear (outlines, :func:`_distance`: gears to their tips, bars and
    link plates as the hulls of their bosses, pins, pulleys to their flanges, belts along their band, rods)."""
    c = poses.part_center[ax.id]
    for p in mech.parts:
        if p.limb != ax.limb or p.id in own or not reaches(catalog, p, zr):
            continue
        dist = _distance(mech, catalog, poses, p, c)
        if dist is None:
            continue
        # A part that keeps its place relative to the axle (the rocker bonded on the axle's plate) only has to
        # miss it; one that moves past it keeps the full clearance.
        still = float(dist.max() - dist.min()) < 1e-6
        if float(dist.min()) < (radius - mech.layout.clearance_mm + STILL_CLEARANCE_MM if still else radius):
            return p.id
    return None


def _distance(mech: Mechanism, catalog: Catalog, poses, p: Part, c: np.ndarray) -> np.ndarray | None:  # noqa: ANN001
    """Distance from points ``c`` (n, 2) to part ``p``'s outline at each sampled angle (None: not modelled)."""
    def seg(a: np.ndarray, b: np.ndarray, r1: float, r2: float | None = None) -> np.ndarray:
        return _capsule_distance(c, a, b, r1, r1 if r2 is None else r2)

    def along(origin: np.ndarray, ang: np.ndarray, length: float) -> np.ndarray:
        return origin + length * np.stack([np.cos(ang), np.sin(ang)], axis=1)

    if isinstance(p, SpurGear):
        return np.linalg.norm(c - poses.part_center[p.id], axis=1) - (p.pitch_radius_mm + p.module_mm)
    if isinstance(p, CamPlate):  # a disc round its axle to its largest radius
        return np.linalg.norm(c - poses.part_center[p.id], axis=1) - float(p.radius_mm)
    if isinstance(p, Roller):
        return np.linalg.norm(c - poses.part_center[p.id], axis=1) - float(p.outer_mm) / 2
    if isinstance(p, Follower):  # its gear's tip circle, and its arm out to the roller's pin (a boss round it)
        o, a = poses.part_center[p.id], poses.part_angle[p.id]
        tip = np.linalg.norm(c - o, axis=1) - (p.pitch_radius_mm + p.module_mm)
        end = o + float(p.arm_mm) * np.stack([np.cos(a), np.sin(a)], axis=1)
        return np.minimum(tip, _capsule_distance(c, o, end, float(p.width_mm) / 2, max(float(p.width_mm) / 2, 2.7 + WOOD_MM) + 0.5))
    # Bosses as cadgen cuts them (holes a little over size, WOOD_MM of wood round them), with half a millimetre
    # to spare: a pin's end, an axle's end, a rocker's or link plate's hub round its bond pins.
    pin_boss = PIN_BOSS_MM
    hub = BOND_PIN_RADIUS_MM + pin_boss + 0.5
    if isinstance(p, CouplerBar):
        ends = poses.coupler_ends[p.id]
        return seg(ends[:, 0], ends[:, 1], max(float(p.width_mm) / 2, pin_boss))
    if isinstance(p, LinkPlate):  # as cut: the hull of its hub, its far end and every axle it carries
        o, a = poses.link_origin[p.link], poses.link_angle[p.link]
        half = float(p.width_mm) / 2 + 1.0
        circles = [(0.0, 0.0, hub), (float(p.length_mm), 0.0, half)]
        circles += [(float(q.position_mm[0]), float(q.position_mm[1]), half) for q in mech.parts_of(Axle)
                    if q.carrier == p.link and q.position_mm is not None]
        # The pins through it (bonds) or reaching into it (a rocker's pivot), each with its boss.
        for pin in mech.parts_of(Pin, p.limb):
            if (pin.fit == "bond" and p.id in pin.joins) or pin.reaches == p.id:
                pts = to_frame(poses, mech.part(pin.joins[0]), p, [tuple(q) for q in pin.at_mm])
                circles += [(x, y, pin_boss + 0.5) for x, y in pts]
        d, ca, sa = c - o, np.cos(a), np.sin(a)  # the points in the plate's frame
        local = np.stack([ca * d[:, 0] + sa * d[:, 1], -sa * d[:, 0] + ca * d[:, 1]], axis=1)
        return polygon_distance(local, circles_hull(circles))
    if isinstance(p, (CrankBar, RockerBar)):
        o, a = poses.part_center[p.id], poses.part_angle[p.id]
        r1 = hub if isinstance(p, RockerBar) else max(float(p.width_mm) / 2, 2.7 + WOOD_MM) + 0.5
        return seg(o, along(o, a, float(p.length_mm)), r1, max(float(p.width_mm) / 2, pin_boss) + 0.5)
    if isinstance(p, Pin):  # each pin in the frame of the first part it joins
        return np.min([np.linalg.norm(c - pin_track(poses, mech, p, k), axis=1) for k in range(len(p.at_mm))],
                      axis=0) - float(p.diameter_mm) / 2
    if isinstance(p, Collar) and isinstance(mech.get_part(p.axle), Pin):  # a retaining washer on a pin's end
        track = pin_track(poses, mech, mech.part(p.axle))
        return np.linalg.norm(c - track, axis=1) - catalog.get(p.catalog_id).outer_diameter_mm / 2
    if isinstance(p, (Pulley, Collar, Spacer, Axle)) and p.axle in poses.part_center:
        if isinstance(p, Pulley):
            r = catalog.get(p.catalog_id).flange_diameter_mm / 2
        elif isinstance(p, Collar):  # a collar or a push-on retainer
            r = catalog.get(p.catalog_id).outer_diameter_mm / 2
        else:
            r = float(getattr(p, "outer_mm", 0.0) or getattr(p, "diameter_mm", 0.0)) / 2
        return np.linalg.norm(c - poses.part_center[p.axle], axis=1) - r
    if isinstance(p, Belt):
        a, b = (mech.part(q) for q in p.pulleys)
        if a.axle in poses.part_center and b.axle in poses.part_center:
            r = max(catalog.get(q.catalog_id).pitch_radius_mm for q in (a, b)) + 1.0
            return seg(poses.part_center[a.axle], poses.part_center[b.axle], r)
    return None


# The wood cadgen keeps round a hole (its bars' and plates' bosses: Fabrication.min_wall_mm's default).
WOOD_MM = 2.5
PIN_BOSS_MM = (PIN_DIAMETER_MM + 0.4) / 2 + WOOD_MM  # a pin's hole as cut and the wood round it


def _fit_axles(mech: Mechanism, T: float) -> Mechanism:
    """Each limb axle spans just the layers of the parts on it and of the plate that carries it (ends flush)."""
    plate_z = {p.link: p.z_mm for p in mech.parts_of(LinkPlate)}
    for ax in list(mech.parts_of(Axle)):
        if ax.limb is None:
            continue
        spans = [q.z_mm for q in mech.on_axle(ax.id) if q.z_mm is not None]
        spans.append(plate_z.get(ax.carrier, (0.0, T)) if ax.carrier != "body" else (0.0, T))
        mech = mech.replace_part(replace(ax, z_mm=(_r(min(z[0] for z in spans)), _r(max(z[1] for z in spans)))))
    return mech


def _drive_span(lay, pos_d, crank_mm, e1: np.ndarray, e2: np.ndarray) -> float:  # noqa: ANN001
    """Distance from the crank's trace in the limb's plane to the root gear's axle, mm."""
    from solver.layout import crank_trace

    joint = np.asarray(lay.joint_mm, dtype=float)
    trace = crank_trace(lay.plane, joint, np.asarray(crank_mm, dtype=float))
    axle = joint + pos_d[0] * e1 + pos_d[1] * e2
    return float(np.linalg.norm(axle - trace))


def _as_built(catalog: Catalog, choice, span: float):  # noqa: ANN001
    """A belt choice with its span and slack recomputed for the positions as cut."""
    from dataclasses import replace

    from parts_catalog import GT2_PITCH_MM
    from solver.layout import belt_length

    r1 = catalog.get(choice.driver).pitch_radius_mm
    r2 = catalog.get(choice.driven).pitch_radius_mm
    length = catalog.get(choice.belt).pitch_length_mm
    return replace(choice, center_mm=span, slack_teeth=(length - belt_length(span, r1, r2)) / GT2_PITCH_MM)


def _axle_for(catalog: Catalog, belts: list) -> float:
    """Axle diameter for an axle carrying the given belts' pulleys (their bore), else 5 mm."""
    bores = [5.0]
    for b in belts:
        if b is None:
            continue
        for pid in (b.driver, b.driven):
            bores.append(catalog.get(pid).bore_mm)
    return max(bores)


def _rigid_bonds(parts: list[dict], joints: list[dict], limb: str, T: float, catalog: Catalog,
                 g: float) -> list[dict]:
    """Two dowel pins through each fixed bone's link plate and the plate it is fixed to, where nothing else
    holds them at their angle.

    A fixed bone's link (a ``rigid`` joint) lies face to face on its parent's plate: the body plate (a fixed
    root bone) or the upper link's plate (a fixed forearm or shin), at the joint between them. Axles of a
    module built on it that pass through both plates (two or more: :func:`_retain` runs them on through the
    body plate) fix the angle already; otherwise two bond pins go through both plates beside the joint, as
    between a rocker and its link plate, their at_mm in the child plate's frame.
    """
    out = []
    for j in joints:
        if j["kind"] != "rigid" or not j["child"].startswith(f"{limb}/"):
            continue
        child = f"{j['child']}/plate"
        parent = f"{limb}/body_plate" if j["parent"] == "body" else f"{j['parent']}/plate"
        through = [q for q in parts if q["kind"] == "axle" and q.get("carrier") == j["child"]]
        if j["parent"] == "body" and len(through) >= 2:
            continue
        zs = [q["z_mm"] for q in parts if q["id"] in (child, parent)]
        z0 = min(z[0] for z in zs) if j["parent"] != "body" else 0.0
        z1 = max(z[1] for z in zs)
        pin_id, pin_len = _pin_id(catalog, PIN_DIAMETER_MM, z1 - z0, most=z1 - z0 + 2 * g)
        proud = (pin_len - (z1 - z0)) / 2
        at = _bond_at()
        out.append({"id": f"{j['child']}/bond", "kind": "pin", "source": "catalog", "diameter_mm": PIN_DIAMETER_MM,
                    "limb": limb, "module": None, "carrier": j["child"], "catalog_id": pin_id, "at_mm": at,
                    "fit": "bond", "quantity": 2, "joins": [child, parent],
                    "z_mm": [_r(z0 - proud), _r(z1 + proud)]})
    return out


def _bond_at() -> list[list[float]]:
    """A bond's two pins round a joint, either side of the part's axis, in its frame."""
    return [[_r(BOND_PIN_RADIUS_MM * math.cos(a)), _r(BOND_PIN_RADIUS_MM * math.sin(a))]
            for a in (math.radians(BOND_PIN_ANGLE_DEG), -math.radians(BOND_PIN_ANGLE_DEG))]


def _pin_id(catalog: Catalog, diameter: float, length: float, most: float) -> tuple[str, float]:
    """The catalogue's shortest dowel pin of this diameter at least ``length`` and under ``most`` long."""
    pins = sorted((f.length_mm, f.id) for f in catalog.fasteners if f.kind == "dowel_pin"
                  and abs(f.diameter_mm - diameter) < 1e-9 and length - 1e-9 <= f.length_mm < most - 1e-9)
    if not pins:
        raise DesignError(f"the catalogue has no {diameter:g} mm dowel pin from {length:g} to under {most:g} mm long "
                          "(through two layers of the sheet)", file="fasteners.csv", field="length_mm")
    return pins[0][1], float(pins[0][0])


def _axle_id(catalog: Catalog, diameter: float) -> str | None:
    for a in catalog.axles:
        if abs(a.diameter_mm - diameter) < 1e-9 and a.profile in ("round", "d_shaft"):
            return a.id
    return None


def with_cams(analysis: MotionAnalysis, fit: MotionFit, layout: Layout, settings: LayoutSettings | None = None,
              cams: str = "auto", parts_per_degree: float = 2.0
              ) -> tuple[MotionFit, Layout, dict[tuple[str, str], CamChoice]]:
    """The fit and layout to build, and the cam choices (:func:`choose_cams`).

    A cam turns once per cycle relative to its link, its input gear D ``reduction`` times (1, or 2 where its
    parent swings too fast for one: :attr:`solver.cam.CamModule.reduction`). Where one is chosen for a module the
    four-bar fit turned at another speed, that module is retimed to ``reduction`` turns (same sense) and the
    layout solved again (it picks the belt pulleys for the new ratio); the cams are then chosen on that layout,
    each at the speed its module now turns. Should a retimed joint then get no cam (its four-bar was fitted at
    the other speed), nothing is retimed and those joints keep their four-bars.
    """
    from cadgen_base.errors import CadgenError
    from solver.layout import solve_layout

    chosen = choose_cams(fit, layout, settings, cams, parts_per_degree)
    retime = {k: c.module.reduction for k, c in chosen.items()
              if c.chosen and c.module is not None and abs(_module_of(fit, *k).turns) != c.module.reduction}
    if not retime:
        return fit, layout, chosen

    def keep_fourbars() -> tuple[MotionFit, Layout, dict[tuple[str, str], CamChoice]]:
        return fit, layout, {k: (replace(c, chosen=False, reason=f"{c.reason}; but its module turns "
                                          f"{abs(_module_of(fit, *k).turns)} times per cycle, and retimed to "
                                          f"{retime[k]} the layout found no cam") if k in retime else c)
                             for k, c in chosen.items()}

    chains = []
    for cf in fit.chains:
        bones = tuple(replace(b, module=replace(b.module, turns=int(math.copysign(retime[(cf.name, b.name)],
                                                                                    b.module.turns))))
                      if (cf.name, b.name) in retime else b for b in cf.bones)
        chains.append(replace(cf, bones=bones))
    retimed = replace(fit, chains=tuple(chains))
    try:
        lay = solve_layout(analysis, retimed, settings)
    except CadgenError:
        return keep_fourbars()
    again = choose_cams(retimed, lay, settings, cams, parts_per_degree, retime=False)
    if any(not again[k].chosen for k in retime):
        return keep_fourbars()
    return retimed, lay, {k: (replace(c, reason=c.reason + f" (its module retimed from {_module_of(fit, *k).turns:+d} "
                                                             f"to {retime[k]} turn{'s' if retime[k] > 1 else ''} "
                                                             "per cycle)") if k in retime else c)
                          for k, c in again.items()}


def cam_roller(catalog: Catalog) -> Bearing:
    """A cam's roller: the catalogue's smallest ball bearing on the pins' diameter."""
    return min((b for b in catalog.bearings if abs(b.bore_mm - PIN_DIAMETER_MM) < 1e-9),
               key=lambda b: b.outer_diameter_mm)


def _module_of(fit: MotionFit, limb: str, bone: str):  # noqa: ANN202
    return next(b for b in fit.chain(limb).bones if b.name == bone).module


def choose_cams(fit: MotionFit, layout: Layout, settings: LayoutSettings | None = None, cams: str = "off",
                parts_per_degree: float = 2.0, limb: str | None = None, retime: bool = True
                ) -> dict[tuple[str, str], CamChoice]:
    """Per (limb, bone) whether it gets a cam module (``cams="auto"``) instead of its four-bar, where the error
    saved is worth the parts added (:func:`solver.cam.choose_cam`): the last moving bone of a limb whose module
    is built on a moving link (a shin, a forearm), and the root bone of a limb whose next bone moves too (a
    thigh, an upper arm: its cam on the body plate). Empty when ``cams`` is ``off``.

    The two depend on each other: the root cam's track keeps clear of what the next module puts in its back
    disc's layer (:func:`_carried`), and the next bone's cam turns with its parent as the root cam moves it. So
    the next bone is planned on its parent's four-bar, the root on that, the next again on the root's cam, until
    neither changes (three passes at most; else the root keeps its four-bar). With ``limb``, that limb's only.

    A cam turns once per cycle relative to its link; a knee's may be driven through a gear A twice gear D's size
    (its input D then turns twice per cycle), tried where one to one finds none: its parent's swing takes half as
    much off the cam's turn. With ``retime`` (the caller retimes the modules, :func:`with_cams`) any module may
    get a cam; without, only one whose module already turns at the speed that cam needs."""
    if cams == "off":
        return {}
    s = settings or LayoutSettings()
    room, plan = _cam_plan(s)
    out: dict[tuple[str, str], CamChoice] = {}
    for cf in fit.chains if limb is None else (fit.chain(limb),):
        knee_args, root_args = _cam_args(cf, layout), _cam_args(cf, layout, root=True)

        def knee_cam(parent_turn: np.ndarray | None) -> CamChoice | None:
            if knee_args is None:
                return None
            bone, turn, link, child, _ = knee_args
            return choose_cam(cf.name, bone.name, bone.target, bone.rms_deg, bone.module.turns,
                              turn if parent_turn is None else parent_turn, link, s.gear_module_mm,
                              parts_per_degree, room, plan, child_mm=child,
                              reductions=_reductions(bone.module.turns, KNEE_REDUCTIONS, retime))

        knee = knee_cam(None)
        root = None
        if root_args is not None:
            bone, turn, link, child, gd = root_args
            seen: list[tuple] = []
            carried = None
            for _ in range(3):
                again = _carried(cf, layout, knee, s.gear_module_mm, room)
                if again == carried:  # the same room: the root's cam as before, the next bone planned on it
                    break
                carried = again
                root = choose_cam(cf.name, bone.name, bone.target - gd, bone.rms_deg, bone.module.turns, turn, link,
                                  s.gear_module_mm, parts_per_degree, room, plan, child_mm=child, carried=carried[0],
                                  under=carried[1], reductions=_reductions(bone.module.turns, (1,), retime))
                if not root.chosen:
                    break
                key = _plan_key(root.module)
                if key in seen:  # the next bone was planned on this very motion
                    break
                seen.append(key)
                knee = knee_cam(cam_motion(root.module, bone.module.turns, turn) + gd)
            else:
                root = replace(root, chosen=False, reason="its cam and the next bone's would not settle on one "
                                                          "another (three passes): it keeps its four-bar")
                knee = knee_cam(None)
        for c in (root, knee):
            if c is not None:
                out[(cf.name, c.bone)] = c
    return out


# A knee's cam through gear A one and two times gear D's size; a root's parent is the body, which does not turn.
KNEE_REDUCTIONS = (1, 2)


def _reductions(turns: int, allowed: tuple[int, ...], retime: bool) -> tuple[int, ...]:
    """The reductions a cam may be planned at for a module turning ``turns`` per cycle: any allowed when the
    module will be retimed, else only the one its speed already gives."""
    return allowed if retime else tuple(r for r in allowed if r == abs(turns))


def _plan_key(m: CamModule) -> tuple:
    return (m.teeth_a, m.teeth_k, m.teeth_f, m.follower_mm, m.arm_mm, m.series, m.reduction)


def _carried(cf: Any, layout: Layout, knee: CamChoice | None, m: float, room: CamRoom
             ) -> tuple[tuple[tuple[float, float, float, float, float, float], ...],
                        tuple[tuple[float, float, float], ...]]:
    """What a limb's first link carries where a root cam turns, in its frame (:func:`solver.cam.plan_cam_module`):
    in the back disc's layer, the next module's gears D (on J) and A (gear module ``m``; the hull of the two) and
    a cam's follower axle F with its sleeve, and in the track's layer the link's plate grown round that F (its
    plate along its axis the planner keeps clear of itself), as bars; under the plate, in the follower's layer,
    the stops on the ends of that module's axles A and F, as circles."""
    stop = float(room.stop_mm) / 2
    if knee is not None and knee.chosen and knee.module is not None:
        k = knee.module
        a, tip_d, tip = k.gear_a_mm(m), m * (k.teeth_d / 2 + 1), m * (k.teeth_a / 2 + 1)
        fx, fy = k.follower_mm
        sleeve, half = float(room.spacer_mm) / 2, float(room.plate_mm)
        length = float(layout.limb(cf.name).link_mm[0])
        # The link's plate, in the track's layer, is cut round F too (off its axis): its hull's two edges to F.
        plate = ((0.0, 0.0, float(room.joint_mm), fx, fy, half), (fx, fy, half, length, 0.0, half))
        return (((0.0, 0.0, tip_d, a, 0.0, tip), (fx, fy, sleeve, fx + 1e-3, fy, sleeve)) + plate,
                ((a, 0.0, stop), (fx, fy, stop)))
    ml = next(q for q in layout.limb(cf.name).modules if q.bone == cf.bones[1].name)
    tip = ml.gear_center_mm / 2 + m
    return ((0.0, 0.0, tip, ml.gear_center_mm, 0.0, tip),), ((ml.gear_center_mm, 0.0, stop),)


def cam_link_floor(fit: MotionFit, layout: Layout, limb: str, settings: LayoutSettings | None = None,
                   parts_per_degree: float = 2.0, longest: float = 1.6, tolerance_mm: float = 2.0,
                   root: bool = False, knee: CamChoice | None = None,
                   relayout: Callable[[float], Layout | None] | None = None,
                   budget: float = math.inf) -> float | None:
    """The shortest parent link (D to J, mm) on which the limb's last bone (``root``: its first, D on the body
    plate) would get a cam module it is worth (:func:`choose_cams`), up to ``longest`` times the link the layout
    made; None when none is.

    On a link the cam's room grows with its length (more length for gear A, the follower and the track before
    J), so the shortest is found by bisection to ``tolerance_mm``. A root gear D_1 further out also turns: it
    stays at its drive belt's span from the crank (the belt itself chosen again), so the thigh swings past it at
    another angle, and room is not monotonic in the length. With ``relayout`` (the layout with D_1 at least
    that far out; None when there is none) the lengths are scanned upwards in steps of twice ``tolerance_mm``
    on the layout each gives, and the first is kept where :func:`choose_cams` picks the root cam without taking
    the next bone's cam (``knee``, the choice so far; also what the back disc must clear) away. The scan stops
    once the layout's energy has risen ``budget`` above its own at the current length (a longer floor only
    constrains the layout more, so it can only cost more: no cam found further out could pay for it).
    """
    s = settings or LayoutSettings()
    cf = fit.chain(limb)
    first = _cam_args(cf, layout, root)
    if first is None:
        return None
    room, plan = _cam_plan(s)

    def works(length: float, lay: Layout) -> bool:
        bone, turn, link, child, gd = _cam_args(cf, lay, root)
        if not root or relayout is None:
            link = length  # (the child link keeps its length: the floor lengthens only the parent)
        bars, under = _carried(cf, lay, knee, s.gear_module_mm, room) if root else ((), ())
        return choose_cam(limb, bone.name, bone.target - gd, bone.rms_deg, bone.module.turns, turn, link,
                          s.gear_module_mm, parts_per_degree, room, plan, child, bars, under,
                          reductions=(1,) if root else KNEE_REDUCTIONS).chosen

    link = first[2]
    if root and relayout is not None:
        bone, nxt = first[0].name, cf.bones[1].name
        # The longest first: where even it takes no cam, the scan is not run (room is not monotonic in the
        # length, so this may miss a shorter one; it saves a scan of 20-30 layouts where the joint's swing
        # leaves no room at any length, as the jumping jacks' upper arms).
        far = relayout(link * longest)
        if far is None or not works(link * longest, far):
            return None
        here = relayout(link)
        for length in np.arange(link + 2 * tolerance_mm, link * longest + 1e-9, 2 * tolerance_mm):
            lay = relayout(float(length))
            if lay is None:
                continue
            if here is not None and lay.objective - here.objective > budget:
                return None
            if not works(float(length), lay):
                continue
            both = choose_cams(fit, lay, s, "auto", parts_per_degree, limb)  # the next bone planned on the root cam
            if both[(limb, bone)].chosen and (knee is None or not knee.chosen or both[(limb, nxt)].chosen):
                return float(length)
        return None
    lo, hi = link, link * longest
    if works(lo, layout):
        return lo
    if not works(hi, layout):
        return None
    while hi - lo > tolerance_mm:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if works(mid, layout) else (mid, hi)
    return hi


def _cam_args(cf: Any, layout: Layout, root: bool = False) -> tuple[Any, np.ndarray, float, float, float] | None:
    """The bone a cam may drive in this limb, its parent's turn over the cycle, the parent link's length (D to
    J), the child's and the angle of D to J in the parent's frame (the cam planner's x axis); None when the limb
    has no such bone.

    Without ``root``: its last bone, when its module is on a moving link (D on the parent's joint, J along the
    link). With ``root``: its first, when it moves and so does the next (D on the body plate, J at the origin,
    as the layout put them)."""
    bones = list(cf.bones)
    if len(bones) < 2 or bones[1].module is None or (root and bones[0].module is None):
        return None
    parent, bone = (None, bones[0]) if root else (bones[0], bones[1])
    lay = layout.limb(cf.name)
    ml = next(m for m in lay.modules if m.bone == bone.name)
    link = ml.gear_center_mm + round(ml.bars_mm[2], 2)  # J where the four-bar's layout put it
    if root:
        return (bone, np.zeros(bone.target.size), link, float(lay.link_mm[0]),
                math.radians(lay.root_direction_deg) + math.pi)
    turn = parent.fitted if parent.module is not None else np.full(bone.target.size, float(parent.target[0]))
    return bone, np.asarray(turn, dtype=float), link, float(lay.link_mm[1]), 0.0


def _cam_plan(s: LayoutSettings) -> tuple[CamRoom, CamModuleSettings]:
    """What the parts round a cam module take, from the catalogue, and the planner's settings."""
    catalog = load_catalog(s.catalog)
    tube = sleeve_tube(catalog, 5.0)
    collar = min((c for c in catalog.collars if c.bore_mm >= 5.0), key=lambda c: c.outer_diameter_mm, default=None)
    pin_boss = PIN_BOSS_MM
    # The track is planned for the roller the module is built with.
    plan = CamModuleSettings(roller_mm=float(cam_roller(catalog).outer_diameter_mm) / 2, running_mm=RUNNING_MM)
    room = CamRoom(axle_mm=5.0, hub_mm=float(collar.outer_diameter_mm) if collar is not None else 10.0,
                   spacer_mm=float(tube.diameter_mm) if tube is not None else 10.0,
                   joint_mm=BOND_PIN_RADIUS_MM + pin_boss + 0.5, bond_mm=BOND_PIN_RADIUS_MM + pin_boss,
                   pin_room_mm=2 * pin_boss,
                   bar_mm=float(s.bar_width_mm),
                   clearance_mm=float(s.clearance_mm), plate_mm=float(s.plate_width_mm) / 2,
                   stop_mm=max([float(c.outer_diameter_mm) for c in (collar,) if c is not None]
                               + [float(f.head_diameter_mm) for f in (fastener(catalog, "push_on_retainer", 5.0),)
                                  if f is not None] + [10.0]))
    return room, plan


def _in_frame(m: CamModule, origin: tuple[float, float], rot: float) -> CamModule:
    """A cam module planned in its own frame (D at the origin, J along +x) seen from its carrier's, where D is
    at ``origin`` and J at angle ``rot`` from it: F placed, angles turned (the follower's series is a function of
    the cam's angle, itself turned), the child mounted ``rot`` further. The ring's pins are in the cam's own
    frame and stay."""
    if origin == (0.0, 0.0) and rot == 0.0:
        return m
    c, s_ = math.cos(rot), math.sin(rot)
    fx, fy = m.follower_mm
    ser = list(m.series)
    ser[0] += rot
    for k in range(1, (len(ser) - 1) // 2 + 1):  # f(theta - rot) + rot, term by term
        a, b = ser[2 * k - 1], ser[2 * k]
        ck, sk = math.cos(k * rot), math.sin(k * rot)
        ser[2 * k - 1], ser[2 * k] = a * ck - b * sk, a * sk + b * ck
    return replace(m, follower_mm=(origin[0] + c * fx - s_ * fy, origin[1] + s_ * fx + c * fy), series=tuple(ser),
                   link0_rad=m.link0_rad + rot)


def _cam_module(cam: CamChoice, catalog: Catalog, pid: Callable[..., str], mname: str, lname: str, carrier: str,
                limb: str, gear_module: float, T: float, W: float, g: float, base: float,
                axles: tuple[str, str, str], pos_j: tuple[float, float], plate_length: float,
                frame: tuple[tuple[float, float], float] = ((0.0, 0.0), 0.0)
                ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any]]:
    """The document entries of a cam module on its parent link (:mod:`solver.cam`): gears D and A, the track
    (inner cam and ring glued on a back disc, all turning with A), the follower on its own axle F, the knee gear
    K on J bonded to the child link's plate, the roller on its pin; the graph's edges; the limb's record.

    Layers from the carrier plate: gears D and A; the follower and K; the track beside the link plate (bonded
    on K); the back disc on the track.

    ``frame`` is where the planner's frame (D at its origin, J along +x) lies in the carrier's: D's place and
    the angle of D to J (a root module's, on the body plate; on a link, D is at its origin and J along it).
    """
    (ox, oy), rot = frame
    m: CamModule = _in_frame(cam.module, (ox, oy), rot)
    ax_a, ax_j, ax_d = axles
    ax_f = pid(mname, "axle_F")
    xa = m.gear_a_mm(gear_module)
    pos_a = (ox + xa * math.cos(rot), oy + xa * math.sin(rot))
    gear_z = [base + T + g, base + 2 * T + g]
    fol_z = [base + 2 * T + 2 * g, base + 3 * T + 2 * g]
    plate_z = [fol_z[1], fol_z[1] + T]
    track_z = [base + 3 * T + 3 * g, base + 4 * T + 3 * g]
    back_z = [track_z[1], track_z[1] + T]
    common = {"limb": limb, "module": mname, "carrier": carrier}
    f_rel = np.array([m.follower_mm[0] - pos_a[0], m.follower_mm[1] - pos_a[1]])
    ring_r = m.outer_radius_mm  # the ring's (and back disc's) outside radius
    _mu, _rho, _rmin, rmax = track_figures(m.series, f_rel, m.arm_mm)
    roller = cam_roller(catalog)
    r_roll = float(roller.outer_diameter_mm) / 2
    inner_max = rmax - r_roll - RUNNING_MM / 2
    parts: list[dict[str, Any]] = []
    parts.append({"id": ax_f, "kind": "axle", "source": "catalog", "catalog_id": _axle_id(catalog, 5.0),
                  "diameter_mm": 5.0, **common, "axle": ax_f,
                  "position_mm": [_r(m.follower_mm[0]), _r(m.follower_mm[1])],
                  "z_mm": [_r(base - 40.0), _r(fol_z[1])]})
    gear = {"kind": "spur_gear", "source": "laser", "teeth": m.teeth_a, "module_mm": gear_module,
            "pitch_radius_mm": _r(gear_module * m.teeth_a / 2), "thickness_mm": T, **common,
            "z_mm": [_r(gear_z[0]), _r(gear_z[1])], "fixed_to_axle": True}
    parts.append({**gear, "id": pid(mname, "D"), "axle": ax_d, "position_mm": [_r(ox), _r(oy)],
                  "teeth": m.teeth_d, "pitch_radius_mm": _r(gear_module * m.teeth_d / 2)})
    parts.append({**gear, "id": pid(mname, "A"), "axle": ax_a, "position_mm": [_r(pos_a[0]), _r(pos_a[1])],
                  "angle0_rad": _r(rot)})
    inner = pid(mname, "cam_inner")
    plate = {"kind": "cam_plate", "source": "laser", "thickness_mm": T, **common, "track": inner,
             "position_mm": [_r(pos_a[0]), _r(pos_a[1])], "angle0_rad": _r(rot)}
    parts.append({**plate, "id": inner, "role": "inner", "axle": ax_a, "radius_mm": _r(inner_max),
                  "z_mm": [_r(track_z[0]), _r(track_z[1])]})
    parts.append({**plate, "id": pid(mname, "cam_ring"), "role": "ring", "axle": None,
                  "radius_mm": _r(ring_r), "z_mm": [_r(track_z[0]), _r(track_z[1])]})
    parts.append({**plate, "id": pid(mname, "cam_back"), "role": "back", "axle": ax_a,
                  "radius_mm": _r(ring_r), "z_mm": [_r(back_z[0]), _r(back_z[1])]})
    # The ring is pinned to the back disc where the plan put the pins (the inner cam and the back disc are keyed
    # on A's axle, so the three line up).
    ring_pins = [[_r(x), _r(y)] for x, y in m.ring_pins_mm]
    follower = pid(mname, "follower")
    parts.append({"id": follower, "kind": "follower", "source": "laser", **common, "axle": ax_f,
                  "position_mm": [_r(m.follower_mm[0]), _r(m.follower_mm[1])], "z_mm": [_r(fol_z[0]), _r(fol_z[1])],
                  "teeth": m.teeth_f, "module_mm": gear_module, "pitch_radius_mm": _r(gear_module * m.teeth_f / 2),
                  "arm_mm": _r(m.arm_mm), "width_mm": 8.0, "thickness_mm": T,
                  "angle0_rad": _r(float(eval_series(m.series, np.full(1, rot))[0]))})
    knee = pid(mname, "K")
    parts.append({"id": knee, "kind": "spur_gear", "source": "laser", "teeth": m.teeth_k, "module_mm": gear_module,
                  "pitch_radius_mm": _r(gear_module * m.teeth_k / 2), "thickness_mm": T, **common, "axle": ax_j,
                  "position_mm": [_r(pos_j[0]), _r(pos_j[1])], "z_mm": [_r(fol_z[0]), _r(fol_z[1])],
                  "fixed_to_axle": False, "angle0_rad": 0.0})
    # The roller stands half the layer gap off the follower, down in the gap and up into the track: the track's
    # walls face most of its width, and the pin through it, pressed into the follower, ends short of the back
    # disc.
    w = float(roller.width_mm)
    roll_z = (fol_z[1] + g / 2, fol_z[1] + g / 2 + w)
    rid = pid(mname, "roller")
    parts.append({"id": rid, "kind": "roller", "source": "catalog", "catalog_id": roller.id, **common,
                  "on": follower, "at_mm": [_r(m.arm_mm), 0.0], "track": inner,
                  "outer_mm": float(roller.outer_diameter_mm), "bore_mm": float(roller.bore_mm), "width_mm": w,
                  "z_mm": [_r(roll_z[0]), _r(roll_z[1])]})
    # The pin ends flush with the roller's top (it never stands bare in the track); one longer than the follower
    # and the roller stands out under the follower, into the layer gap above the gears (keeping the axial
    # clearance to them).
    top = roll_z[1]
    pin_id, pin_len = _pin_id(catalog, PIN_DIAMETER_MM, top - fol_z[0],
                              most=top - (fol_z[0] - max(0.0, g - AXIAL_CLEARANCE_MM)) + 1e-6)
    pin_z0 = top - pin_len
    pin_doc = {"kind": "pin", "source": "catalog", "diameter_mm": PIN_DIAMETER_MM, **common}
    parts.append({**pin_doc, "id": pid(mname, "pin_roller"), "joins": [follower, rid], "catalog_id": pin_id,
                  "at_mm": [[_r(m.arm_mm), 0.0]], "fit": "pivot", "quantity": 1,
                  "z_mm": [_r(pin_z0), _r(pin_z0 + pin_len)]})
    bond_pin, bond_len = _pin_id(catalog, PIN_DIAMETER_MM, 2 * T, most=2 * T + 2 * g)
    bond = _bond_at()
    proud = (bond_len - 2 * T) / 2
    parts.append({**pin_doc, "id": pid(mname, "bond"), "joins": [knee, pid(lname, "plate")], "catalog_id": bond_pin,
                  "at_mm": bond, "fit": "bond", "quantity": 2,
                  "z_mm": [_r(fol_z[0] - proud), _r(plate_z[1] + proud)]})
    parts.append({**pin_doc, "id": pid(mname, "ring_bond"), "joins": [pid(mname, "cam_back"), pid(mname, "cam_ring")],
                  "catalog_id": bond_pin, "at_mm": ring_pins, "fit": "bond", "quantity": 2,
                  "z_mm": [_r(track_z[0] - proud), _r(back_z[1] + proud)]})
    parts.append({"id": pid(lname, "plate"), "kind": "link_plate", "source": "laser", "thickness_mm": T,
                  "width_mm": W, "length_mm": plate_length, "link": pid(lname), **common, "carrier": pid(lname),
                  "axle": ax_j, "position_mm": [0.0, 0.0], "z_mm": [_r(plate_z[0]), _r(plate_z[1])]})
    ratio = -m.teeth_f / m.teeth_k
    joints = [
        {"kind": "mesh", "parent": pid(mname, "D"), "child": pid(mname, "A"), "carrier": carrier,
         "ratio": _r(-m.teeth_d / m.teeth_a)},
        {"kind": "fixed", "parent": pid(mname, "A"), "child": inner, "offset_rad": 0.0},
        {"kind": "fixed", "parent": inner, "child": pid(mname, "cam_back"), "offset_rad": 0.0},
        {"kind": "fixed", "parent": pid(mname, "cam_back"), "child": pid(mname, "cam_ring"), "offset_rad": 0.0},
        {"kind": "cam", "parent": inner, "child": follower, "carrier": carrier, "roller": rid,
         "arm_mm": _r(m.arm_mm), "running_mm": RUNNING_MM, "series": [_r(v) for v in m.series]},
        {"kind": "mesh", "parent": follower, "child": knee, "carrier": carrier, "ratio": _r(ratio)},
        {"kind": "mount", "parent": knee, "child": pid(lname), "offset_rad": _r(m.link0_rad)},
    ]
    record = {"teeth_a": m.teeth_a, "reduction": m.reduction, "teeth_k": m.teeth_k, "teeth_f": m.teeth_f,
              "arm_mm": _r(m.arm_mm),
              "max_pressure_deg": _r(m.max_pressure_deg), "min_curvature_mm": _r(m.min_curvature_mm),
              "radius_mm": _r(m.outer_radius_mm), "rms_deg": _r(m.rms_deg),
              "fourbar_rms_deg": _r(cam.fourbar_rms_deg), "parts_added": PARTS_ADDED}
    return parts, joints, record
