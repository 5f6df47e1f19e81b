"""Layout: tooth counts, stock pulleys and belts, millimetres, one crank (paper 3.3, 3.4).

The motion fit fixes each module's bar *ratios* and whole speeds; the layout
chooses the sizes, as one mixed-integer program for the whole figure
(PuLP + its bundled CBC):

* figure scale ``lam`` (mm per mocap unit), continuous;
* per module: tooth count ``k`` of gears D and A (14..80 at the gear module,
  so ``2 r_D = module * k``), linkage scale ``w`` (mm per ground length, so
  the bars are ``w b``, ``w c``, ``w``, ``w h``; the shortest at least 8 mm);
* per belt (the belt Q_1 of a two-module limb, and each limb's drive belt
  from the crank): a one-hot choice over (pulley pair with the exact speed
  ratio, stock belt) combinations. For each combination the centre distances
  that leave 0..1 tooth of slack are precomputed from the exact open-belt
  length, so the choice and the slack are linear (disjunctive
  formulation, no big-M): this is how the quadratic belt terms stay exact
  and the model small.

Hard constraints (the paper's "layout parameters"): D and A equal;
``s_{l_1} = 2 r_{A_2} + w_2 g_2`` (D, A and J collinear along the link);
the belt's centre distance equals the distance of its pulleys' axles; the
drive belt reaches the crank: the root gear D_1 sits on a circle of radius
``d_1 = 2 r_{D_1} + w_1`` around the limb's joint J_1 (the direction of
module 1 on the body is free and is solved afterwards), so the crank's
distance must lie in ``[lam D - d_1, lam D + d_1]``.

Energy (weights 5, 5, 1, 1 by default): link lengths against the scaled
bone lengths (L1, mm), left/right symmetry of those links (mm), belt slack
(teeth), figure size (cm of height).

The crank turns once per motion cycle, behind the torso (out of every
sagittal limb's reach) at its mid height, with its axle along the body's left
axis (so its plane is sagittal). Limbs in the sagittal plane take
their drive belt straight from it (parallel planes); limbs in the coronal or
transverse plane get a 1:1 mitre bevel pair from the catalogue and, for arms,
a shoulder plate to carry their modules (paper 3.4).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal
from functools import lru_cache

import numpy as np
import pulp

from parts_catalog import GT2_PITCH_MM, Belt, Catalog, Pulley, load_catalog
from solver.analysis import PLANE_NAMES, MotionAnalysis, _PLANE_BASIS
from cadgen_base.errors import CadgenError, InfeasibleDesignError
from solver.fourbar import coupler_pivot_clearance
from solver.motion import FitStatus, MotionFit


CRANK_SHAFT_MM = 5.0  # the crank shaft's diameter (solver.mechanism.build makes it; its pulleys take this bore)
# The largest bore of a chained belt's driven pulley R_1: it is keyed to the hub J_1, round which the rocker and link
# plate are bonded by pins 7 mm from its axis (solver.mechanism.build.BOND_PIN_RADIUS_MM); an 8 mm hole there
# leaves 1.3 mm of wood to a pin's hole.
MAX_HUB_BORE_MM = 5.0
MIN_TEETH_IN_MESH = 6  # GT2 teeth a belt must keep on each pulley (with its tensioner's idler pushed in)
# What the idler's push takes off a short belt's wrap on its smaller pulley, in teeth: a chained belt Q_1 (40-60 mm
# spans) whose pair leaves fewer than MIN_TEETH_IN_MESH + this before the push finds no place for its idler (seen:
# 32 : 16 teeth on 42.7 mm, 7.4 teeth in mesh, none of 60 places tried kept 6).
IDLER_PUSH_TEETH = 2.0
UNTENSIONED_TEETH = 10.0  # what such a pair costs in the layout's objective, in teeth of belt slack


@dataclass(frozen=True)
class LayoutSettings:
    """Settings of the layout.

    Attributes:
        gear_module_mm: Module of the laser-cut spur gears.
        min_teeth: Fewest teeth of a laser-cut gear.
        max_teeth: Most teeth of a laser-cut gear.
        min_bar_mm: Shortest four-bar bar (hole to hole).
        max_slack_teeth: Most belt slack allowed, in teeth.
        pulley_clearance_mm: Gap between two pulleys' outer diameters on one belt.
        clearance_mm: Least room between parts in relative motion: the crank's tip and the coupler past the
            pivot J here, and (read off the mechanism's layout) collars, idlers, limb planes and the frame in
            :mod:`solver.mechanism` and :mod:`cadgen.frame`, and the check's threshold. At most the spacer
            washers' thickness, which keeps the layers apart along an axle.
        weights: (proportions, symmetry, belt slack, size).
        max_scale_mm: Largest linkage scale w (mm per ground length).
        max_belt_center_mm: Longest belt span considered (a tabletop figure
            has no use for metre-long belts; fewer choices keep the MIP small).
        belt_window_mm: Belts Q_1 offered span up to this much more than the
            smallest root module.
        bar_width_mm: Width of the bars (the crank's tip must clear the pivot).
        bar_end_radius_mm: Radius of a bar's end round its pin, where the CAD layer grows a boss to keep its
            least wall of wood (0: half the bar's width); the clearances below are kept from it.
        plate_width_mm: Width of a link plate along its length, as cut (what a cam's track must clear).
        axle_radius_mm: Radius of the axles the gears and bars turn on.
        pivot_radius_mm: Radius of a pivot J where the coupler sweeps past it: its axle in the sleeve that holds
            the rocker off the plate below (a 6 mm tube on a 5 mm axle).
        link_floor_mm: Shortest link 1 of a limb, ``((limb, mm), ...)``: where the joint motion and layout
            optimisation (:mod:`solver.mechanism.codesign`) found that a cam module needs a longer parent link.
            Applies to a limb whose second bone moves (its link 1 is the second module's length).
        root_floor_mm: Shortest distance from a limb's root gear D_1 to its joint J_1, ``((limb, mm), ...)``:
            where that optimisation found that a cam module on the body plate needs more room. Applies to a
            limb whose two bones move (D_1 to J_1 is the span of belt Q_1).
        catalog: Catalogue folder (None: the shipped one).
        time_limit_s: Solver time limit.
        solver: ``cbc`` (PuLP's bundled CBC) or ``highs`` (needs highspy).
    """

    gear_module_mm: float = 1.75
    min_teeth: int = 14
    max_teeth: int = 80
    min_bar_mm: float = 8.0
    max_slack_teeth: float = 1.0
    pulley_clearance_mm: float = 3.0
    clearance_mm: float = 1.0
    weights: tuple[float, float, float, float] = (5.0, 5.0, 1.0, 1.0)
    max_scale_mm: float = 400.0
    max_belt_center_mm: float = 250.0
    belt_window_mm: float = 40.0
    bar_width_mm: float = 8.0
    bar_end_radius_mm: float = 0.0
    plate_width_mm: float = 18.0
    axle_radius_mm: float = 2.5
    pivot_radius_mm: float = 3.0
    link_floor_mm: tuple[tuple[str, float], ...] = ()
    root_floor_mm: tuple[tuple[str, float], ...] = ()
    catalog: str | None = None
    time_limit_s: float = 20.0
    solver: Literal["cbc", "highs"] = "cbc"


class LayoutStatus(str, Enum):
    """Outcome of the layout MIP."""

    OPTIMAL = "optimal"
    """CBC proved the layout optimal."""
    FEASIBLE = "feasible"
    """A layout was found but not proven optimal within the time limit."""


@dataclass(frozen=True)
class BeltChoice:
    """A belt with its two pulleys.

    Attributes:
        driver: Catalogue id of the driving pulley.
        driven: Catalogue id of the driven pulley.
        belt: Catalogue id of the belt.
        driver_teeth: Teeth of the driver.
        driven_teeth: Teeth of the driven pulley.
        center_mm: Centre distance of the two axles.
        slack_teeth: Belt length minus the length the centre distance needs, in teeth.
    """

    driver: str
    driven: str
    belt: str
    driver_teeth: int
    driven_teeth: int
    center_mm: float
    slack_teeth: float


@dataclass(frozen=True)
class ModuleLayout:
    """Sizes of one oscillation module.

    Attributes:
        bone: The bone it drives.
        index: 1 for the module on the body, 2 for the one on link 1.
        teeth: Teeth of gears D and A.
        gear_center_mm: Distance D to A (``module * teeth``).
        scale_mm: Linkage scale w (mm per ground length).
        crank_mm: Input crank B, hole to hole.
        rocker_mm: Output crank C.
        ground_mm: A to J.
        coupler_mm: Coupler.
        turns: Signed input-crank turns per cycle (from the fit).
    """

    bone: str
    index: int
    teeth: int
    gear_center_mm: float
    scale_mm: float
    crank_mm: float
    rocker_mm: float
    ground_mm: float
    coupler_mm: float
    turns: int

    @property
    def bars_mm(self) -> tuple[float, float, float, float]:
        """(crank, rocker, ground, coupler)."""
        return (self.crank_mm, self.rocker_mm, self.ground_mm, self.coupler_mm)


@dataclass(frozen=True)
class LimbLayout:
    """Sizes and placement of one limb.

    Attributes:
        name: Chain name.
        plane: Its plane.
        joint_mm: J1 in body axes (forward, left, up), mm, from the hips' midpoint.
        link_mm: Lengths of link 1 and link 2 (joint to joint / to the end), mm.
        bone_mm: The scaled mocap bone lengths, mm.
        modules: Its modules, root first.
        chain_belt: Belt Q_1 from D_1 to J_1 (two-module limbs), else None.
        drive: Drive belt from the crank to the root gear, None for a still limb.
        root_direction_deg: In-plane angle of the line J_1 -> D_1 (0 = down),
            chosen so the drive belt fits; 0 when D_1 sits on J_1.
        bevel: Catalogue id of the mitre pair turning the drive into the limb's
            plane, or None for a sagittal limb.
        shoulder_plate: True when the limb needs a support plate of its own.
    """

    name: str
    plane: str
    joint_mm: tuple[float, float, float]
    link_mm: tuple[float, float]
    bone_mm: tuple[float, float]
    modules: tuple[ModuleLayout, ...]
    chain_belt: BeltChoice | None
    drive: BeltChoice | None
    root_direction_deg: float
    bevel: str | None
    shoulder_plate: bool


@dataclass(frozen=True)
class Layout:
    """The layout of the whole figure.

    Attributes:
        status: See :class:`LayoutStatus`.
        scale_mm: Figure scale, mm per mocap unit.
        crank_mm: Crank axle position in body axes, mm (its axis is ``left``).
        limbs: One per chain.
        objective: MIP objective.
        energy: The four energy terms (proportions mm, symmetry mm, slack teeth, size cm).
        variables: MIP variables.
        binaries: Binary variables.
        constraints: MIP constraints.
        time_s: Seconds to build and solve the MIP.
    """

    status: LayoutStatus
    scale_mm: float
    crank_mm: tuple[float, float, float]
    limbs: tuple[LimbLayout, ...]
    objective: float
    energy: dict[str, float] = field(default_factory=dict)
    variables: int = 0
    binaries: int = 0
    constraints: int = 0
    time_s: float = 0.0

    def limb(self, name: str) -> LimbLayout:
        """The limb called ``name``."""
        for lb in self.limbs:
            if lb.name == name:
                return lb
        raise KeyError(name)


def belt_length(center: float, r1: float, r2: float) -> float:
    """Exact pitch length of an open belt round two pulleys of pitch radii r1, r2."""
    d = abs(r1 - r2)
    if center <= d:
        return math.inf
    return 2 * math.sqrt(center * center - d * d) + math.pi * (r1 + r2) + 2 * d * math.asin(d / center)


def center_for_length(length: float, r1: float, r2: float) -> float | None:
    """Centre distance at which an open belt of ``length`` is exactly tight.

    Starts from the usual approximation ``L = 2C + pi (r1 + r2) + (r1 - r2)^2 / C``
    (a quadratic in C), then Newton steps on the exact length.
    """
    d = abs(r1 - r2)
    if belt_length(d + 1e-9, r1, r2) > length:
        return None
    k = length - math.pi * (r1 + r2)
    c = 0.25 * (k + math.sqrt(max(k * k - 8 * d * d, 0.0)))
    c = max(c, d + 1e-6)
    for _ in range(30):
        f = belt_length(c, r1, r2) - length
        slope = 2 * math.sqrt(max(1 - (d / c) ** 2, 0.0))  # dL/dC of the exact formula
        if slope < 1e-12:
            break
        step = f / slope
        c = max(c - step, d + 1e-9)
        if abs(step) < 1e-10:
            break
    return c


@dataclass(frozen=True)
class _Combo:
    driver: Pulley
    driven: Pulley
    belt: Belt
    lo: float  # centre distance at max slack
    hi: float  # centre distance at zero slack


def _combos(catalog: Catalog, ratio: float, settings: LayoutSettings, max_center: float = 600.0,
            driver_bore: float | None = None, driven_bore: float | None = None,
            max_driven_bore: float | None = None) -> list[_Combo]:
    """All (driver, driven, belt) with driver/driven teeth = ``ratio`` exactly, and their centre ranges.

    ``driver_bore``, ``driven_bore``: the pulleys' bores must be these (None: any); ``max_driven_bore``: the
    driven pulley's is at most this. They filter before the pruning (:func:`_prune`), which would otherwise keep
    one of two pulleys that differ only in bore and then lose both to the filter.
    """
    return list(_combos_cached(catalog, round(ratio, 9), settings.max_slack_teeth, settings.pulley_clearance_mm,
                               max_center, driver_bore, driven_bore, max_driven_bore))


def _bore_fits(p: Pulley, bore: float | None, most: float | None = None) -> bool:
    return (bore is None or abs(p.bore_mm - bore) < 1e-9) and (most is None or p.bore_mm <= most + 1e-9)


@lru_cache(maxsize=64)
def _combos_cached(catalog: Catalog, ratio: float, max_slack: float, clearance: float, max_center: float,
                   driver_bore: float | None, driven_bore: float | None,
                   max_driven_bore: float | None) -> tuple[_Combo, ...]:
    out = []
    for p in catalog.pulleys:
        if not _bore_fits(p, driver_bore):
            continue
        for r in catalog.pulleys:
            if abs(p.teeth / r.teeth - ratio) > 1e-9 or not _bore_fits(r, driven_bore, max_driven_bore):
                continue
            min_center = 0.5 * (p.flange_diameter_mm + r.flange_diameter_mm) + clearance
            for b in catalog.belts:
                hi = center_for_length(b.pitch_length_mm, p.pitch_radius_mm, r.pitch_radius_mm)
                lo = center_for_length(b.pitch_length_mm - max_slack * GT2_PITCH_MM,
                                       p.pitch_radius_mm, r.pitch_radius_mm)
                if hi is None or lo is None or hi < min_center or lo > max_center:
                    continue
                out.append(_Combo(p, r, b, max(lo, min_center), hi))
    return tuple(_prune(out))


def _combo_cost(c: _Combo) -> float:
    """Size of a combination's pulleys (cm of pitch diameter): smaller is more compact."""
    return (c.driver.pitch_diameter_mm + c.driven.pitch_diameter_mm) / 10.0


def teeth_in_mesh(teeth: int, pitch_r: float, other_r: float, center: float) -> float:
    """Teeth of a pulley of pitch radius ``pitch_r`` in mesh with an open belt to one of ``other_r`` at ``center``."""
    wrap = math.pi + 2 * math.asin(max(-1.0, min(1.0, (pitch_r - other_r) / center)))
    return teeth * wrap / (2 * math.pi)


def tension_margin_teeth(c: _Combo) -> float:
    """Teeth in mesh on a combination's smaller pulley at its shortest centre distance, less the minimum and the
    idler's push (:data:`IDLER_PUSH_TEETH`): below 0 its tensioner would leave too few."""
    p, r = c.driver, c.driven
    least = min(teeth_in_mesh(p.teeth, p.pitch_radius_mm, r.pitch_radius_mm, c.lo),
                teeth_in_mesh(r.teeth, r.pitch_radius_mm, p.pitch_radius_mm, c.lo))
    return least - MIN_TEETH_IN_MESH - IDLER_PUSH_TEETH


def _prune(combos: list[_Combo]) -> list[_Combo]:
    """Drop combinations whose centre range cheaper ones already cover.

    A combination is only worth a binary if some centre distance is reachable
    with it and with no cheaper one; this keeps the model small (the smallest
    pulley pair with every belt covers most distances already).
    """
    kept: list[_Combo] = []
    covered: list[tuple[float, float]] = []
    for c in sorted(combos, key=lambda c: (_combo_cost(c), c.lo)):
        lo, hi = c.lo, c.hi
        # Is [lo, hi] inside the union of covered intervals?
        pos = lo
        for a, b in covered:
            if a <= pos + 1e-9 and b > pos:
                pos = b
            if pos >= hi:
                break
        if pos >= hi - 1e-9:
            continue
        kept.append(c)
        covered.append((lo, hi))
        covered.sort()
        merged: list[tuple[float, float]] = []
        for a, b in covered:
            if merged and a <= merged[-1][1] + 1e-12:
                merged[-1] = (merged[-1][0], max(merged[-1][1], b))
            else:
                merged.append((a, b))
        covered = merged
    return kept


def _closest_ratio(catalog: Catalog, ratio: float) -> str:
    best = min(((abs(p.teeth / r.teeth - ratio), p, r) for p in catalog.pulleys for r in catalog.pulleys),
               key=lambda x: x[0], default=None)
    if best is None:
        return "the catalogue has no pulleys"
    _, p, r = best
    return f"closest is {p.teeth}:{r.teeth} = {p.teeth / r.teeth:.3f} ({p.id} driving {r.id})"


def crank_trace(plane: str, joint: np.ndarray, crank: np.ndarray) -> np.ndarray:
    """Where the crank's drive enters a limb's plane (body axes, any unit).

    Sagittal limbs: the crank shaft itself pierces the plane. Coronal limbs: a mitre pair on the shaft
    under the joint turns the drive to an axle along forward. Transverse limbs: to a vertical axle.
    """
    if plane == "sagittal":
        return np.array([crank[0], joint[1], crank[2]])
    if plane == "coronal":  # a mitre pair on the crank shaft under the joint, output axle along forward
        return np.array([joint[0], joint[1], crank[2]])
    return np.array([crank[0], joint[1], joint[2]])  # transverse: output axle vertical


def solve_layout(analysis: MotionAnalysis, fit: MotionFit, settings: LayoutSettings | None = None,
                 diagnose: bool = True) -> Layout:
    """Solve the layout MIP for the whole figure.

    Args:
        diagnose: When no layout exists, re-solve with each bound relaxed to say which one blocks it
            (the diagnosis itself runs with this off, so it never recurses).

    Raises:
        InfeasibleDesignError: No layout exists; the message says which bound
            (a pulley ratio the catalogue lacks, the tooth or bar bounds, the
            belts) makes it impossible.
    """
    s = settings or LayoutSettings()
    t_start = time.perf_counter()
    catalog = load_catalog(s.catalog)
    if any(c.status is FitStatus.NOT_CONVERGED for c in fit.chains):
        bad = [c.name for c in fit.chains if c.status is FitStatus.NOT_CONVERGED]
        raise InfeasibleDesignError(f"the motion fit did not converge for {', '.join(bad)}; no layout attempted")
    chains = {c.name: c for c in analysis.chains}
    # The crank sits behind the body, out of reach of every limb swinging in a sagittal plane, at the
    # torso's mid height, so its shaft can pass through all the limb planes without meeting a moving part.
    crank = np.mean([c.root_position for c in analysis.chains], axis=0)
    crank[1] = 0.0
    reach = min(c.root_position[0] - sum(b.length for b in c.bones) for c in analysis.chains)
    crank[0] = reach - 0.15 * max(sum(b.length for b in c.bones) for c in analysis.chains)
    height = float(max(c.root_position[2] for c in analysis.chains) + max(
        sum(b.length for b in chains[n].bones) for n in ("left_leg", "right_leg")))

    # --- per-limb data and the required pulley ratios --------------------------------------------
    limbs = []
    for cf in fit.chains:
        ca = chains[cf.name]
        moving = [(k, b) for k, b in enumerate(cf.bones) if b.module is not None]
        limbs.append((cf, ca, moving))
        if len(moving) == 2:
            ratio = abs(moving[1][1].module.turns / moving[0][1].module.turns)
            if not _combos(catalog, ratio, s, s.max_belt_center_mm):
                raise InfeasibleDesignError(
                    f"{cf.name}: the belt from D_1 to J_1 needs a pulley ratio {ratio:g}:1 "
                    f"({moving[1][1].module.turns:+d} against {moving[0][1].module.turns:+d} turns); "
                    f"{_closest_ratio(catalog, ratio)}")
        if moving:
            ratio = float(abs(moving[0][1].module.turns))
            if not _combos(catalog, ratio, s, s.max_belt_center_mm):
                raise InfeasibleDesignError(
                    f"{cf.name}: the drive belt from the crank needs a pulley ratio {ratio:g}:1; "
                    f"{_closest_ratio(catalog, ratio)}")

    prob = pulp.LpProblem("cadgen_layout", pulp.LpMinimize)
    lam = prob.add_variable("scale_mm", lowBound=1e-3)
    m = s.gear_module_mm
    w_prop, w_sym, w_belt, w_size = s.weights
    obj_prop, obj_sym, obj_belt = [], [], []
    keep: dict[str, dict] = {}
    n_bin = 0
    for cf, ca, moving in limbs:
        rec: dict = {"k": [], "w": [], "combos": {}}
        keep[cf.name] = rec
        for j, (k_bone, bone) in enumerate(moving):
            mod = bone.module
            k = prob.add_variable(f"{cf.name}_k{k_bone + 1}", s.min_teeth, s.max_teeth, cat="Integer")
            wmin = s.min_bar_mm / min(mod.b, mod.c, mod.h, mod.g)
            if wmin > s.max_scale_mm:
                raise InfeasibleDesignError(
                    f"{cf.name} {bone.name}: bars of at least {s.min_bar_mm:g} mm need a linkage scale of "
                    f"{wmin:.0f} mm per ground length, above the largest linkage scale ({s.max_scale_mm:g} mm)")
            # The crank B's tip (a bar's end, its boss included) must pass the pivot J, in the sleeve that holds
            # the rocker up (the sleeve spans the crank's layer): w (g - b) clear by the clearance, like the
            # coupler, and 0.5 mm more, which the retention's outline model adds round a bar's end for the motion between
            # its sampled angles (with only 1 mm it found no room for J's sleeve: seen on two clips).
            end = max(s.bar_width_mm / 2, s.bar_end_radius_mm)
            wmin = max(wmin, (end + s.pivot_radius_mm + s.clearance_mm + 0.5) / (mod.g - mod.b))
            if wmin > s.max_scale_mm:
                raise InfeasibleDesignError(
                    f"{cf.name} {bone.name}: the crank needs a linkage scale of {wmin:.0f} mm to clear its "
                    f"pivot, above the largest linkage scale ({s.max_scale_mm:g} mm)")
            # The coupler (a bar, its ends' bosses included) sweeps past the pivot J's sleeve, in the sleeve's
            # layer: its closest pass keeps the clearance.
            near = coupler_pivot_clearance(mod.b, mod.c, mod.g, mod.h, mod.branch)
            wmin = max(wmin, (end + s.pivot_radius_mm + s.clearance_mm) / max(near, 1e-9))
            if wmin > s.max_scale_mm:
                raise InfeasibleDesignError(
                    f"{cf.name} {bone.name}: the coupler passes {near:.3f} ground lengths from its pivot J; "
                    f"clearing J's sleeve needs a linkage scale of {wmin:.0f} mm, above the largest "
                    f"({s.max_scale_mm:g} mm)")
            w = prob.add_variable(f"{cf.name}_w{k_bone + 1}", wmin, s.max_scale_mm)
            # The pivot J must sit outside gear A: ground >= pitch radius + tip + J's sleeve + clearance (the sleeve
            # that holds the rocker up spans gear A's layer; its bare axle was counted once, 0.5 mm short).
            prob += w * mod.g >= 0.5 * m * k + m + max(s.axle_radius_mm, s.pivot_radius_mm) + s.clearance_mm
            rec["k"].append(k)
            rec["w"].append(w)
        if not moving:
            continue
        # Link 1 carries module 2 (or, bone 1 fixed, the root module sits at J_1 on it).
        if moving[-1][0] == 1:
            k2, w2 = rec["k"][-1], rec["w"][-1]
            s1 = m * k2 + w2 * moving[-1][1].module.g
            rec["s1"] = s1
            floor = dict(s.link_floor_mm).get(cf.name)
            if floor is not None:
                prob += s1 >= floor
            e = prob.add_variable(f"{cf.name}_prop", 0)
            prob += e >= s1 - ca.bones[0].length * lam
            prob += e >= ca.bones[0].length * lam - s1
            obj_prop.append(e)
        # Belt Q_1 (two modules): centre distance = D_1 to J_1 = 2 r_D1 + w_1 g_1. Only belts within
        # a window above the smallest possible module are offered: the size term pushes d_1 down, and
        # the window keeps the model small.
        if len(moving) == 2:
            ratio = abs(moving[1][1].module.turns / moving[0][1].module.turns)
            g1 = moving[0][1].module.g
            d1_min = m * s.min_teeth + rec["w"][0].lowBound * g1
            root_floor = dict(s.root_floor_mm).get(cf.name)
            if root_floor is not None:
                d1_min = max(d1_min, root_floor)
            # P_1 shares D_1's axle with the drive's pulley; a sagittal limb's 1:1 drive has the crank
            # shaft's bore at both ends, so P_1 must have it too (a pulley fits only a rod of its bore).
            same_bore = ca.plane == "sagittal" and abs(abs(moving[0][1].module.turns) - 1) < 1e-9
            # R_1 is keyed to J_1, the hub its rocker and link plate turn on, bonded by pins 7 mm from its axis:
            # wood enough round a hub of at most MAX_HUB_BORE_MM.
            window = [c for c in _combos(catalog, ratio, s, s.max_belt_center_mm,
                                         CRANK_SHAFT_MM if same_bore else None, max_driven_bore=MAX_HUB_BORE_MM)
                      if c.hi >= d1_min and c.lo <= d1_min + s.belt_window_mm]
            if not window:
                raise InfeasibleDesignError(
                    f"{cf.name}: no stock belt with the {ratio:g}:1 pulleys spans {d1_min:.0f}.."
                    f"{d1_min + s.belt_window_mm:.0f} mm, the length of its root module")
            d1 = m * rec["k"][0] + rec["w"][0] * g1
            center, slack, combos, nb = _disjunction(prob, f"{cf.name}_q", window, s, tensioned=True)
            prob += center == d1
            if root_floor is not None:
                prob += d1 >= root_floor
            obj_belt.append(slack)
            rec["combos"]["chain"] = combos
            n_bin += nb
        # Drive belt: crank to the root gear. With bone 1 moving the root gear D_1 sits on a circle of
        # radius d_1 around J_1 (module 1's direction on the body is free), so any belt whose span lies
        # in [lam D - d_1, lam D + d_1] fits; it is chosen after the MIP. With bone 1 fixed the root
        # gear sits on J_1 and the span is lam D exactly: then the belt is part of the MIP.
        trace = crank_trace(ca.plane, ca.root_position, crank)
        rec["dist"] = float(np.linalg.norm(trace - ca.root_position))
        rec["drive_ratio"] = float(abs(moving[0][1].module.turns))
        if moving[0][0] == 1:
            drives = _combos(catalog, rec["drive_ratio"], s, s.max_belt_center_mm,
                             CRANK_SHAFT_MM if ca.plane == "sagittal" else None)
            center, slack, combos, nb = _disjunction(prob, f"{cf.name}_drive", drives, s)
            prob += center == rec["dist"] * lam
            obj_belt.append(slack)
            rec["combos"]["drive"] = combos
            n_bin += nb
    for a, b in (("left_leg", "right_leg"), ("left_arm", "right_arm")):
        if "s1" in keep.get(a, {}) and "s1" in keep.get(b, {}):
            e = prob.add_variable(f"sym_{a}", 0)
            prob += e >= keep[a]["s1"] - keep[b]["s1"]
            prob += e >= keep[b]["s1"] - keep[a]["s1"]
            obj_sym.append(e)
    # Size: the figure's height, plus each module's length (gear centre + ground), in cm.
    size = lam * height / 10.0 + pulp.lpSum(
        (m * k + w) / 10.0 for rec in keep.values() for k, w in zip(rec["k"], rec["w"]))
    prob += w_prop * pulp.lpSum(obj_prop) + w_sym * pulp.lpSum(obj_sym) + w_belt * pulp.lpSum(obj_belt) + w_size * size
    try:
        prob.solve(_solver(s))
        status = pulp.LpStatus[prob.status]
    except pulp.PulpSolverError as exc:
        status = f"solver error: {exc}"
    if status not in ("Optimal",) or lam.value() is None:
        if status == "Not Solved" or time.perf_counter() - t_start >= s.time_limit_s:
            raise InfeasibleDesignError(f"CBC found no optimal layout within layout.time_limit_s = {s.time_limit_s:g} s "
                                        f"(status: {status}); allow it more time", field="layout.time_limit_s")
        raise InfeasibleDesignError(_diagnose(analysis, fit, s, status) if diagnose else
                                    f"no layout exists (CBC: {status})")
    n_vars = prob.numVariables()
    n_cons = prob.numConstraints()
    lam_v = float(lam.value())

    # --- read the solution back -----------------------------------------------------------------
    out = []
    for cf, ca, moving in limbs:
        rec = keep[cf.name]
        mods = []
        for j, (k_bone, bone) in enumerate(moving):
            mod = bone.module
            k = int(round(rec["k"][j].value()))
            w = float(rec["w"][j].value())
            mods.append(ModuleLayout(bone.name, k_bone + 1, k, m * k, w, w * mod.b, w * mod.c, w * mod.g, w * mod.h,
                                     mod.turns))
        joint = ca.root_position * lam_v
        bone_mm = (ca.bones[0].length * lam_v, ca.bones[1].length * lam_v)
        link1 = (mods[-1].gear_center_mm + mods[-1].ground_mm) if moving and moving[-1][0] == 1 else bone_mm[0]
        chain_belt = _chosen(rec["combos"].get("chain"))
        drive = _chosen(rec["combos"].get("drive"))
        direction = 0.0
        if moving and moving[0][0] == 0:
            d = mods[0].gear_center_mm + mods[0].ground_mm
            span = rec["dist"] * lam_v
            # The crank pulley goes on the 5 mm crank shaft (a mitre pair's output axle takes any bore); the
            # driven pulley shares D_1's axle with P_1, so it takes P_1's bore.
            drive = _drive_belt(catalog, rec["drive_ratio"], s, span - d, span + d, cf.name,
                                None if ca.plane != "sagittal" else CRANK_SHAFT_MM,
                                catalog.get(chain_belt.driver).bore_mm if chain_belt else None)
            trace = crank_trace(ca.plane, ca.root_position, crank) * lam_v
            direction = _root_direction(ca.plane, joint, trace, d, drive.center_mm)
        needs_bevel = ca.plane != "sagittal"
        bevel = catalog.bevel_gears[0].id if needs_bevel and catalog.bevel_gears else None
        if needs_bevel and bevel is None:
            raise InfeasibleDesignError(f"{cf.name} moves in the {ca.plane} plane and needs a mitre bevel pair; "
                                        "the catalogue has none")
        out.append(LimbLayout(cf.name, ca.plane, tuple(float(v) for v in joint), (float(link1), bone_mm[1]),
                              bone_mm, tuple(mods), chain_belt, drive, direction, bevel,
                              needs_bevel and cf.name.endswith("arm")))
    energy = {
        # A term whose weight is 0 is left unset by CBC (value None): it counts as 0.
        "proportions_mm": float(sum(v.value() or 0.0 for v in obj_prop)),
        "symmetry_mm": float(sum(v.value() or 0.0 for v in obj_sym)),
        "belt_slack_teeth": float(sum(b.slack_teeth for lb in out for b in (lb.chain_belt, lb.drive) if b)),
        "size_cm": float(pulp.value(size) or 0.0),
    }
    return Layout(LayoutStatus.OPTIMAL, lam_v, tuple(float(v) for v in crank * lam_v), tuple(out),
                  float(pulp.value(prob.objective) or 0.0), energy, n_vars, n_bin, n_cons,
                  time.perf_counter() - t_start)


def _solver(s: LayoutSettings) -> pulp.LpSolver:
    """HiGHS when ``highspy`` is installed and asked for, else PuLP's bundled CBC."""
    if s.solver == "highs":
        return pulp.HiGHS(msg=False, timeLimit=s.time_limit_s)
    return pulp.PULP_CBC_CMD(msg=False, timeLimit=s.time_limit_s)


def _disjunction(prob: pulp.LpProblem, name: str, combos: list[_Combo], s: LayoutSettings, tensioned: bool = False):
    """One-hot choice of a belt combination; returns (centre, slack teeth + pulley size, [(combo, y, u)], binaries).

    The returned cost adds the pulleys' size (cm of pitch diameter, a small
    compactness term) to the slack, so ties go to the smaller pulleys. ``tensioned``: a combination that leaves
    its idler too few teeth in mesh (:func:`tension_margin_teeth`) costs :data:`UNTENSIONED_TEETH` teeth of slack
    more, so it is taken only where no other fits.
    """
    ys, us = [], []
    for i, c in enumerate(combos):
        y = prob.add_variable(f"{name}_y{i}", cat="Binary")
        u = prob.add_variable(f"{name}_u{i}", 0)
        prob += u <= (c.hi - c.lo) * y
        ys.append(y)
        us.append(u)
    prob += pulp.lpSum(ys) == 1
    center = pulp.lpSum(c.lo * y + u for c, y, u in zip(combos, ys, us))
    # Slack falls linearly from max_slack at lo to 0 at hi (the belt length is nearly linear in the centre).
    slack = pulp.lpSum((s.max_slack_teeth + 0.1 * _combo_cost(c)
                        + (UNTENSIONED_TEETH if tensioned and tension_margin_teeth(c) < -1e-9 else 0.0)) * y
                       - u * (s.max_slack_teeth / max(c.hi - c.lo, 1e-9)) for c, y, u in zip(combos, ys, us))
    return center, slack, list(zip(combos, ys, us)), len(ys)


def _drive_belt(catalog: Catalog, ratio: float, s: LayoutSettings, lo: float, hi: float, limb: str,
                driver_bore: float | None = None, driven_bore: float | None = None) -> BeltChoice:
    """The cheapest drive belt whose span can be made exact within ``[lo, hi]`` (zero slack).

    ``driver_bore`` and ``driven_bore``: the pulleys' bores must be these (the crank shaft's diameter, the
    bore of the pulley already on the root gear's axle), or a pulley would not fit its shaft.
    """
    best = None
    for c in _combos(catalog, ratio, s, max(s.max_belt_center_mm, hi), driver_bore, driven_bore):
        if c.hi < lo or c.hi > hi:
            continue
        key = (_combo_cost(c), c.belt.pitch_length_mm)
        if best is None or key < best[0]:
            best = (key, c)
    if best is None:
        raise InfeasibleDesignError(
            f"{limb}: no stock belt with {ratio:g}:1 pulleys spans {max(lo, 0):.0f}..{hi:.0f} mm from the crank "
            "to the root gear" + (f" with pulley bores {driver_bore:g} / {driven_bore:g} mm"
                                  if driver_bore is not None and driven_bore is not None else ""))
    c = best[1]
    return BeltChoice(c.driver.id, c.driven.id, c.belt.id, c.driver.teeth, c.driven.teeth, c.hi, 0.0)


def _chosen(combos) -> BeltChoice | None:  # noqa: ANN001
    if not combos:
        return None
    for c, y, u in combos:
        if y.value() is not None and y.value() > 0.5:
            center = c.lo + float(u.value() or 0.0)
            need = belt_length(center, c.driver.pitch_radius_mm, c.driven.pitch_radius_mm)
            slack = (c.belt.pitch_length_mm - need) / GT2_PITCH_MM
            return BeltChoice(c.driver.id, c.driven.id, c.belt.id, c.driver.teeth, c.driven.teeth, center, slack)
    return None


def _root_direction(plane: str, joint: np.ndarray, trace: np.ndarray, d: float, center: float) -> float:
    """In-plane angle (0 = down) of J_1 -> D_1 putting D_1 at ``center`` from the crank trace.

    Of the two solutions the one pointing more upward (into the body) is taken.
    """
    _, e1, e2 = _PLANE_BASIS[plane]
    v = trace - joint
    p = np.array([v @ e1, v @ e2])
    dist = float(np.hypot(*p))
    base = math.atan2(p[1], p[0])
    if dist < 1e-9 or d < 1e-9:
        return math.degrees(base)
    cos_g = np.clip((dist**2 + d**2 - center**2) / (2 * dist * d), -1, 1)
    gamma = math.acos(cos_g)
    cands = [base + gamma, base - gamma]
    best = min(cands, key=lambda a: math.cos(a))  # cos(angle) is the 'down' component: least is most upward
    return math.degrees(math.atan2(math.sin(best), math.cos(best)))


def _diagnose(analysis: MotionAnalysis, fit: MotionFit, s: LayoutSettings, status: str) -> str:
    """Which bound makes the layout impossible: relax one at a time and see which helps."""
    from dataclasses import replace

    trials = [
        ("the tooth range", replace(s, min_teeth=6, max_teeth=400)),
        ("the minimum bar length", replace(s, min_bar_mm=0.5)),
        ("the belt slack limit / stock belt lengths", replace(s, max_slack_teeth=50.0)),
        ("the largest linkage scale", replace(s, max_scale_mm=5000.0)),
    ]
    for what, relaxed in trials:
        try:
            solve_layout(analysis, fit, relaxed, diagnose=False)
        except CadgenError:
            continue
        return f"no layout exists (CBC: {status}); relaxing {what} makes one, so that bound is what blocks it"
    return f"no layout exists (CBC: {status}), even with each bound relaxed in turn"


__all__ = [
    "BeltChoice",
    "Layout",
    "LayoutSettings",
    "LayoutStatus",
    "LimbLayout",
    "ModuleLayout",
    "PLANE_NAMES",
    "belt_length",
    "center_for_length",
    "solve_layout",
]
