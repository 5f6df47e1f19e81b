"""Joint motion and layout optimisation (the paper's future work, section 5: "a joint (or perhaps iterative)
optimization of these parameters could produce better motion approximations in the final automaton designs").

The fit and the layout were solved one after the other: the fit picks each module's motion, the layout its size,
and the layout keeps the figure as small as its modules allow. That is where the two meet: a cam module, which
replays what a four-bar cannot (:mod:`solver.cam`), needs room on its parent link for gear A, the follower and
its track, and on a small figure a short thigh has none. So the figure the layout made replays its knees worse
than a slightly larger one would.

Here both are judged together, on the mechanism as built (whole teeth, stock pulleys, cut bars, the cam's
series), by one objective:

    E = E_layout + w * (sum over bones of the RMS error as built, deg + parts added / parts_per_degree)

where ``E_layout`` is the layout's own energy (proportions, symmetry, belt slack, size: the MIP's objective) and
``w`` (``fit.motion_weight``) says what one degree of one bone's RMS error is worth in it (the default 5: a
degree is worth 5 cm of the figure's size measure, or 1 mm of a link's proportion error). Round 0 is the
sequential design. Each later round asks, for every bone whose cam had no room on its link, how long that link
must be for a cam worth its parts (:func:`solver.mechanism.build.cam_link_floor`; for a root bone, whose cam
sits on the body plate, how far its gear D_1 must be from its joint), gives the layout those floors and designs
again; a round is kept when it lowers E, and the rounds stop when one does not, or nothing is left
to try.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np

from cadgen_base.errors import CadgenError
from solver.analysis import MotionAnalysis
from solver.cam import PARTS_ADDED, CamChoice, CamStatus
from solver.layout import Layout, LayoutSettings, solve_layout
from solver.mechanism.build import build_mechanism, cam_link_floor, with_cams
from solver.mechanism.fidelity import final_fidelity
from solver.mechanism.model import Mechanism
from solver.motion import MotionFit

FLOOR_MARGIN_MM = 0.05  # the layout's link is read back to 0.01 mm: a floor just met must not round below it
ROOT = "/root"  # a floor's key: ``limb`` floors its link 1, ``limb/root`` its gear D_1's distance from J_1


class CodesignStatus(str, Enum):
    """Outcome of the joint optimisation."""

    IMPROVED = "improved"
    """A later round lowered the objective; its design is the one built."""
    UNCHANGED = "unchanged"
    """Nothing was left to try, or nothing tried was better: the sequential design is built."""
    OFF = "off"
    """Not run (``fit.codesign`` is ``off``): the sequential design."""


@dataclass(frozen=True)
class CodesignRound:
    """One design the optimisation made and judged.

    Attributes:
        index: 0 for the sequential design, then 1, 2 ...
        link_floor_mm: The floors the layout was given, ``((key, mm), ...)``: ``limb`` for its link 1,
            ``limb/root`` for its root gear D_1's distance from J_1 (:data:`ROOT`).
        objective: E (see the module's text).
        layout_energy: The layout's energy E_layout.
        rms_sum_deg: The moving bones' RMS errors as built, summed.
        median_deg: Their median.
        worst_deg: Their largest.
        parts_added: Parts the cam modules add.
        scale_mm: The layout's scale (mm per mocap unit).
        cams: ``limb/bone`` of each joint with a cam module.
        kept: True when this round's design is better than every earlier one.
        note: What the round tried, and why it was or was not kept.
    """

    index: int
    link_floor_mm: tuple[tuple[str, float], ...]
    objective: float
    layout_energy: float
    rms_sum_deg: float
    median_deg: float
    worst_deg: float
    parts_added: int
    scale_mm: float
    cams: tuple[str, ...]
    kept: bool
    note: str

    def to_json(self) -> dict[str, Any]:
        """The round as a JSON object."""
        return {"round": self.index, "link_floor_mm": {k: round(v, 2) for k, v in self.link_floor_mm},
                "objective": round(self.objective, 3), "layout_energy": round(self.layout_energy, 3),
                "rms_sum_deg": round(self.rms_sum_deg, 3), "median_deg": round(self.median_deg, 3),
                "worst_deg": round(self.worst_deg, 3), "parts_added": self.parts_added,
                "scale_mm": round(self.scale_mm, 4), "cams": list(self.cams), "kept": self.kept, "note": self.note}


@dataclass(frozen=True, eq=False)
class Codesign:
    """The result: every round, and the design to build (the kept round's).

    Attributes:
        status: See :class:`CodesignStatus`.
        rounds: Every round, in order.
        fit: The fit to build (cam modules' joints retimed to one turn where they were chosen).
        layout: Its layout.
        cams: The cam choices.
        mechanism: The mechanism.
        final: Its bone RMS as built, ``{limb: {bone: deg}}``.
        motion_weight: ``w`` of the objective.
        time_s: Seconds spent, the sequential design included.
        timings: Of those, the seconds in the layout MIP (``layout_s``), choosing and planning cams and floors
            (``cams_s``) and making and simulating the mechanisms (``mechanism_s``).
    """

    status: CodesignStatus
    rounds: tuple[CodesignRound, ...]
    fit: MotionFit
    layout: Layout
    cams: Mapping[tuple[str, str], CamChoice] = field(repr=False)
    mechanism: Mechanism = field(repr=False)
    final: dict[str, dict[str, float]] = field(repr=False)
    motion_weight: float
    time_s: float
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def chosen(self) -> CodesignRound:
        """The round that is built."""
        return [r for r in self.rounds if r.kept][-1]

    @property
    def gain(self) -> float:
        """How much the objective fell from the sequential design to the one built."""
        return self.rounds[0].objective - self.chosen.objective

    def to_json(self) -> dict[str, Any]:
        """The result as a JSON object (``cadgen solve --json``, the build's summary)."""
        return {"status": self.status.value, "motion_weight": self.motion_weight, "gain": round(self.gain, 3),
                "time_s": round(self.time_s, 2), "rounds": [r.to_json() for r in self.rounds]}


@dataclass(frozen=True, eq=False)
class _Design:
    fit: MotionFit
    layout: Layout
    cams: Mapping[tuple[str, str], CamChoice]
    mechanism: Mechanism
    final: dict[str, dict[str, float]]
    rms: tuple[float, ...]
    parts: int
    energy: float  # E_layout
    objective: float  # E


def objective(layout_energy: float, rms_sum_deg: float, parts_added: int, motion_weight: float,
              parts_per_degree: float) -> float:
    """E = E_layout + w (sum RMS + parts added / parts_per_degree); parts count for nothing when none are added,
    and for everything when a degree buys no part (``parts_per_degree`` 0)."""
    parts = 0.0 if parts_added == 0 else (parts_added / parts_per_degree if parts_per_degree > 0 else math.inf)
    return layout_energy + motion_weight * (rms_sum_deg + parts)


def codesign(name: str, analysis: MotionAnalysis, fit: MotionFit, settings: LayoutSettings | None = None,
             sheet_id: str | None = None, cams: str = "auto", parts_per_degree: float = 2.0,
             motion_weight: float = 5.0, rounds: int = 3, longest: float = 2.0,
             progress: Callable[[str], None] | None = None) -> Codesign:
    """Design the figure, then iterate the layout and the cam modules together while the objective falls.

    Args:
        name: The design's name (the mechanism's).
        analysis, fit: The motion analysis and fit.
        settings: The layout's settings (the floors are added to them).
        sheet_id: The sheet of the laser parts.
        cams, parts_per_degree: As :func:`solver.mechanism.build.with_cams`.
        motion_weight: ``w`` of the objective.
        rounds: Most rounds after the sequential design (0: the sequential design only, status ``off``).
        longest: A link is floored at most this many times the length the layout gave it.
        progress: Called with short progress messages.

    Raises:
        InfeasibleDesignError: The sequential design has no layout (as :func:`solver.layout.solve_layout`).
    """
    t0 = time.perf_counter()
    s = settings or LayoutSettings()
    say = progress or (lambda _m: None)

    times = {"layout_s": 0.0, "cams_s": 0.0, "mechanism_s": 0.0}

    def timed(key: str, t: float) -> None:
        times[key] += time.perf_counter() - t

    def floored(floors: Mapping[str, float]) -> LayoutSettings:
        return replace(s, link_floor_mm=tuple(sorted((k, v) for k, v in floors.items() if not k.endswith(ROOT))),
                       root_floor_mm=tuple(sorted((k[:-len(ROOT)], v) for k, v in floors.items()
                                                  if k.endswith(ROOT))))

    def relayout(floors: Mapping[str, float], key: str) -> Callable[[float], Layout | None]:
        def at(mm: float) -> Layout | None:  # the layout with one more floor
            try:
                return solve_layout(analysis, fit, floored({**floors, key: mm}))
            except CadgenError:
                return None
        return at

    def design(floors: Mapping[str, float]) -> _Design:
        lay_s = floored(floors)
        t = time.perf_counter()
        lay = solve_layout(analysis, fit, lay_s)
        timed("layout_s", t)
        t = time.perf_counter()
        # (a retimed cam module's layout, solved again inside, counts here)
        built, lay, chosen = with_cams(analysis, fit, lay, lay_s, cams, parts_per_degree)
        timed("cams_s", t)
        t = time.perf_counter()
        mech = build_mechanism(name, analysis, built, lay, lay_s, sheet_id, chosen)
        final = final_fidelity(mech, fit)
        timed("mechanism_s", t)
        # The moving bones (a fixed bone's error is its range, whatever is built).
        rms = tuple(float(final[cf.name][b.name]) for cf in fit.chains for b in cf.bones if b.module is not None)
        parts = PARTS_ADDED * sum(c.chosen for c in chosen.values())
        energy = float(lay.objective)
        return _Design(built, lay, chosen, mech, final, rms, parts, energy,
                       objective(energy, sum(rms), parts, motion_weight, parts_per_degree))

    def record(i: int, floors: Mapping[str, float], d: _Design, kept: bool, note: str) -> CodesignRound:
        return CodesignRound(i, tuple(sorted(floors.items())), d.objective, d.energy, float(sum(d.rms)),
                             float(np.median(d.rms)) if d.rms else 0.0,
                             float(max(d.rms, default=0.0)), d.parts,
                             float(d.layout.scale_mm), tuple(f"{k[0]}/{k[1]}" for k, c in d.cams.items() if c.chosen),
                             kept, note)

    best = design({})
    floors: dict[str, float] = {}
    out = [record(0, floors, best, True, "the sequential design: the fit, then the layout, then the cams")]
    for i in range(1, rounds + 1):
        new: dict[str, float] = {}
        for (limb, bone), c in best.cams.items():
            # A bone whose cam had no room, where even a perfect cam would be worth its parts.
            root = bone == fit.chain(limb).bones[0].name
            key = limb + ROOT if root else limb
            if (c.chosen or key in floors or c.module is None or c.module.status is not CamStatus.NO_GEOMETRY
                    or c.fourbar_rms_deg * parts_per_degree <= PARTS_ADDED):
                continue
            say(f"joint optimisation: how far {limb}'s gear D_1 must be from J_1 for a cam on its {bone} ..." if root
                else f"joint optimisation: how long {limb}'s link must be for a cam on its {bone} ...")
            t = time.perf_counter()
            knee = best.cams.get((limb, fit.chain(limb).bones[1].name)) if root else None
            # The most the layout's energy may rise and still leave E lower: what the cam would save at best
            # (the four-bar's error down to its target's smoothing), less what its parts cost.
            budget = motion_weight * (c.fourbar_rms_deg - c.module.rms_deg - PARTS_ADDED / parts_per_degree)
            f = cam_link_floor(fit, best.layout, limb, s, parts_per_degree, longest, root=root, knee=knee,
                               relayout=relayout(floors, key), budget=budget)
            timed("cams_s", t)
            if f is not None:
                new[key] = f + FLOOR_MARGIN_MM
        if not new:
            break
        trial = {**floors, **new}
        what = ", ".join(f"{k[:-len(ROOT)]}'s gear D_1 at least {v:.0f} mm from J_1" if k.endswith(ROOT) else
                         f"{k}'s link 1 at least {v:.0f} mm" for k, v in sorted(new.items()))
        say(f"joint optimisation, round {i}: {what} ...")
        try:
            cand = design(trial)
        except CadgenError as exc:
            out.append(CodesignRound(i, tuple(sorted(trial.items())), math.inf, math.inf, math.inf, math.inf,
                                     math.inf, 0, 0.0, (), False, f"{what}: no design ({exc.message})"))
            break
        e_best, e_cand = best.objective, cand.objective
        kept = e_cand < e_best - 1e-9
        out.append(record(i, trial, cand, kept, f"{what}: E {e_best:.1f} -> {e_cand:.1f}, "
                                               + ("kept" if kept else "not kept")))
        if not kept:
            break
        best, floors = cand, trial
    status = (CodesignStatus.OFF if rounds == 0 else
              CodesignStatus.IMPROVED if len([r for r in out if r.kept]) > 1 else CodesignStatus.UNCHANGED)
    return Codesign(status, tuple(out), best.fit, best.layout, best.cams, best.mechanism, best.final,
                    motion_weight, time.perf_counter() - t0, {k: round(v, 3) for k, v in times.items()})


__all__ = ["Codesign", "CodesignRound", "CodesignStatus", "codesign", "objective"]
