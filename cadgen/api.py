"""cadgen's public Python API: solve a design, build it, check it, in a few lines.

>>> import cadgen
>>> sol = cadgen.solve("examples/walker/design.json")          # analysis, fit, layout, mechanism
>>> sol.summary["summary"]["median_rms_deg"]                     # doctest: +SKIP
2.83
>>> res = cadgen.build(sol, out="outputs/walker")               # every output file, atomically
>>> res.ok, res.figures["parts"], res.out_dir                   # doctest: +SKIP
(True, 102, PosixPath('outputs/walker'))
>>> assembly = res.assembly()    # a build123d shape: show() it in ocp_vscode or Jupyter  # doctest: +SKIP
>>> cadgen.check(res.out_dir, samples=360).ok                   # doctest: +SKIP
True

The command line (:mod:`cadgen.cli`) only parses arguments, calls these and
prints what they return. Every error is a :class:`~cadgen_base.errors.CadgenError`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cadgen_base.errors import CadgenError
from solver.mechanism.model import Mechanism

Progress = Callable[[str], None] | None
MAX_SAMPLES = 3600  # crank angles of a check: one every 0.1 deg is far finer than any part moves


@dataclass(frozen=True, eq=False)
class Solution:
    """A solved design: every stage's result.

    Attributes:
        design: The design (:class:`cadgen.design.Design`).
        analysis: The motion analysis (:class:`solver.analysis.MotionAnalysis`).
        fit: The motion fit (:class:`solver.motion.MotionFit`).
        layout: The layout (:class:`solver.layout.Layout`), or None if not asked for.
        mechanism: The mechanism (what mechanism.json holds), or None.
        final: Bone RMS (deg) of the mechanism as built, ``{limb: {bone: rms}}``, or None.
        timings: Seconds per stage.
        codesign: The joint motion and layout optimisation's rounds
            (:class:`solver.mechanism.codesign.Codesign`), or None without a layout.
    """

    design: Any
    analysis: Any
    fit: Any
    layout: Any = None
    mechanism: Mechanism | None = None
    final: dict[str, dict[str, float]] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    codesign: Any = None

    @property
    def ok(self) -> bool:
        """Every limb's optimiser converged."""
        return bool(self.fit.ok)

    @property
    def summary(self) -> dict[str, Any]:
        """The ``cadgen solve --json`` document (without the layout part)."""
        doc = solve_document(self.design, self.analysis, self.fit, self.timings)
        if self.final is not None:
            rms = []
            for ch in doc["chains"]:
                for b in ch["bones"]:
                    b["rms_final_deg"] = self.final[ch["name"]][b["name"]]
                    if not b["fixed"]:
                        rms.append((b["rms_final_deg"], f"{ch['name']} {b['name']}"))
            if rms:
                import statistics

                worst = max(rms)
                # As built: the mechanism simulated from the crank (cam modules where they were chosen).
                doc["summary"].update(final_median_rms_deg=float(statistics.median(r for r, _ in rms)),
                                      final_worst_rms_deg=worst[0], final_worst_bone=worst[1])
        if self.codesign is not None:
            doc["codesign"] = self.codesign.to_json()
        return doc


@dataclass(frozen=True, eq=False)
class BuildResult:
    """What a build wrote.

    Attributes:
        out_dir: The output folder.
        figures: Counts, gear pairs, collision summary, timings (the ``cadgen build --json`` document).
        mechanism: The mechanism that was built.
    """

    out_dir: Path
    figures: dict[str, Any]
    mechanism: Mechanism

    @property
    def ok(self) -> bool:
        """The assembly check passed (no overlap, every fit and joint real), or none was asked for."""
        col = self.figures.get("collision")
        return col is None or bool(col["ok"])

    def assembly(self) -> Any:
        """The assembly read back from ``assembly.step`` as a build123d shape (to ``show()`` or measure)."""
        import build123d as bd

        return bd.import_step(str(self.out_dir / "assembly.step"))


def _design(design: Any) -> Any:
    from cadgen.design import Design, load_design

    return design if isinstance(design, Design) else load_design(design)


def solve(design: Any, *, progress: Progress = None, layout: bool = True, fit_workers: int | None = None,
          analysis: Any = None) -> Solution:
    """Analyse the design's clip, fit every limb and (by default) lay the figure out.

    Args:
        design: A design file's path or a loaded :class:`~cadgen.design.Design`.
        progress: Called with short progress messages.
        layout: Also solve the layout and make the mechanism.
        fit_workers: Processes for the motion fit (default: `CADGEN_FIT_WORKERS`, else one per core; 1 fits
            here).
        analysis: The design clip's analysis if the caller already made it (it is not made again).
    """
    from solver.motion import default_workers, fit_motion

    d = _design(design)
    # Read here, not in the fit: an error in the environment is no error of the design's motion.
    workers = fit_workers if fit_workers is not None else default_workers()
    say = progress or (lambda _m: None)
    timings: dict[str, float] = {}
    if analysis is None:
        analysis = _analyse(d, timings)
    _refuse_unusable(analysis, d)
    t0 = time.perf_counter()
    try:
        fit = fit_motion(analysis, d.fit, progress, workers=workers)
    except CadgenError as exc:
        raise type(exc)(f"{exc.message} in {d.bvh.name}", file=d.path, field="motion") from None
    timings["fit_s"] = time.perf_counter() - t0
    if not layout:
        return Solution(d, analysis, fit, timings=timings)
    from solver.mechanism import attach_fidelity
    from solver.mechanism.codesign import codesign

    say("solving the layout ...")
    # The one sheet of the design (fabrication.sheet) sets the laser parts' thickness in the mechanism,
    # and from it in the STEP, the BOM and the nesting.
    try:
        co = codesign(d.name, analysis, fit, d.layout, d.fabrication.sheet, d.fit.cams, d.fit.parts_per_degree,
                      d.fit.motion_weight, rounds=0 if d.fit.codesign == "off" else 3, progress=say)
    except CadgenError as exc:
        raise type(exc)(exc.message, file=d.path, field=exc.field or "layout") from None
    timings.update(co.timings)
    mech = attach_fidelity(co.mechanism, fit, co.final)
    return Solution(d, analysis, fit, co.layout, mech, co.final, timings, co)


def _analyse(d: Any, timings: dict[str, float]) -> Any:
    """Read and analyse the design's clip, the two stages' seconds into ``timings``."""
    from solver.analysis import analyze
    from solver.bvh import read_bvh

    t0 = time.perf_counter()
    clip = read_bvh(d.bvh)
    timings["read_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    analysis = analyze(clip, d.analysis)
    timings["analysis_s"] = time.perf_counter() - t0
    return analysis


def _refuse_unusable(analysis: Any, d: Any) -> None:
    """A clip with no motion cycle, or in which nothing moves, makes no automaton: say so instead of fitting."""
    from cadgen_base.errors import CycleError
    from solver.analysis import AnalysisStatus

    if analysis.status is AnalysisStatus.NOT_PERIODIC:
        raise CycleError(f"no repeating motion cycle found in {d.bvh.name} (closure over the whole clip "
                         f"{analysis.cycle.closure_deg:.0f} deg): choose one with motion.frames [start, end]",
                         file=d.path, field="motion.frames")
    if analysis.status is AnalysisStatus.NO_MOTION:
        raise CycleError(f"no bone of {d.bvh.name} moves more than "
                         f"{math.degrees(d.analysis.fixed_threshold_rad):.0f} deg over its cycle: there is no "
                         "motion to replay", file=d.path, field="motion")


def _preload_cad() -> None:
    """Import the CAD layer (build123d and OCP take seconds) while the motion fit runs in its workers."""
    try:
        import cadgen.outputs  # noqa: F401
    except Exception:  # noqa: BLE001 - the main thread's own import reports any error properly
        pass


def is_mechanism_file(path: Path) -> bool:
    """Whether ``path`` looks like a mechanism.json (decided by its name, else a look inside)."""
    import os
    import re
    import stat

    if path.name == "mechanism.json":
        return True
    if path.name == "design.json":
        return False
    try:
        # stat first: opening a FIFO would block until something writes to it.
        if not stat.S_ISREG(os.stat(path).st_mode):
            return False
        with open(path, "rb") as f:
            data = f.read(16 << 20)  # keys are sorted: "schema" comes late in a mechanism.json
    except (OSError, ValueError):
        return False  # load_design says what is wrong with it
    return re.search(rb'"schema"\s*:\s*"cadgen\.mechanism"', data) is not None


def build(source: Any, out: str | Path | None = None, *, angle_deg: float = 0.0, check_samples: int = 90,
          progress: Progress = None) -> BuildResult:
    """Make every output of a design or mechanism into ``out`` (default ``outputs/<name>/``), atomically.

    The output folder is checked (and its staging folder made) before any work, so a bad folder fails at once;
    see :mod:`cadgen.outdir` for what it may be.

    Args:
        source: A :class:`Solution`, a design (path or :class:`~cadgen.design.Design`), a mechanism.json path,
            a :class:`~solver.mechanism.Mechanism` or its JSON document.
        out: The output folder.
        angle_deg: Crank angle of the STEP assembly and the picture.
        check_samples: Crank angles of the collision check (0 skips it).
        progress: Called with short progress messages.
    """
    import solver.layout  # noqa: F401 - the solver's imports first, so the two threads import disjoint modules
    import solver.motion  # noqa: F401
    from cadgen.design import Design
    from cadgen.fabrication import Fabrication
    from cadgen.mechfile import load_mechanism, validate_mechanism
    from cadgen.outdir import Staging, check_path_text, check_target

    if not (isinstance(angle_deg, (int, float)) and math.isfinite(angle_deg) and abs(angle_deg) <= 1e6):
        raise CadgenError(f"--angle must be a number of degrees, got {angle_deg}")
    if not (isinstance(check_samples, int) and 0 <= check_samples <= MAX_SAMPLES):
        raise CadgenError(f"--check-samples must be 0..{MAX_SAMPLES}, got {check_samples}")
    t_start = time.perf_counter()
    sol: Solution | None = source if isinstance(source, Solution) else None
    design = mech = None
    where = "mechanism"
    if sol is not None:
        design, mech = sol.design, sol.mechanism
        if mech is None:
            raise CadgenError("the solution has no mechanism (solved with layout=False)")
    elif isinstance(source, (dict, Mechanism)):
        mech = validate_mechanism(source)
    elif isinstance(source, Design):
        design = source
    else:
        path = Path(source)
        check_path_text(path, "input")
        where = str(path)
        if is_mechanism_file(path):
            mech = load_mechanism(path)
        else:
            design = _design(path)
    name = design.name if design is not None else mech.name
    staging = Staging(check_target(Path(out) if out is not None else Path("outputs") / name))
    with staging:
        timings: dict[str, float] = {}
        summary: dict[str, Any] = {}
        fit = None
        if design is not None:
            if sol is None:
                # The analysis first (milliseconds, but slowed many times by an import holding the GIL), then
                # the CAD imports in a thread while the fit's worker processes run.
                early: dict[str, float] = {}
                analysis = _analyse(design, early)
                preload = threading.Thread(target=_preload_cad, name="cadgen-preload", daemon=True)
                preload.start()
                sol = solve(design, progress=progress, analysis=analysis)
                preload.join()  # no thread may run when build_outputs forks its background job
                sol = replace(sol, timings={**early, **sol.timings})
            mech, fit = sol.mechanism, sol.fit
            summary = sol.summary
            timings.update(sol.timings)
            fab = design.fabrication
            where = str(design.path)
        else:
            fab = Fabrication()
        from cadgen.outputs import build_outputs

        fab.check(mech, where)
        fig = build_outputs(mech, fab, staging.target, angle_deg, summary, progress, check_samples, fit,
                            staging=staging)
        timings.update(fig["timings"])
        timings["total_s"] = time.perf_counter() - t_start
        fig["timings"] = timings
        fig["summary"] = summary.get("summary", {})
        if summary.get("codesign"):
            fig["codesign"] = summary["codesign"]
        return BuildResult(staging.target, fig, mech)


def check(source: Any, *, samples: int = 360, clearance_mm: float | None = None, out: str | Path | None = None,
          progress: Progress = None) -> CheckResult:
    """Move every part through one crank turn and test every pair for collisions (manifold3d).

    Args:
        source: A :class:`~solver.mechanism.Mechanism` (or its JSON document), a mechanism.json or output folder,
            a design, or a :class:`Solution`.
        samples: Crank angles over the turn.
        clearance_mm: Least room between parts in relative motion; closer pairs fail (default: the
            mechanism's ``layout.clearance_mm``).
        out: Where collision.json/.md/.png go (default: beside the mechanism if that folder is a cadgen output,
            else ``outputs/<name>/``).

    Returns:
        The report and where it was written.
    """
    from cadgen.collide import check_collisions, write_report
    from cadgen.fabrication import Fabrication
    from cadgen.mechfile import load_mechanism, validate_mechanism
    from cadgen.outdir import check_path_text, check_target, is_cadgen_output, prepare_folder

    if not (isinstance(samples, int) and 1 <= samples <= MAX_SAMPLES):
        raise CadgenError(f"--samples must be 1..{MAX_SAMPLES}, got {samples}")
    if clearance_mm is not None and not (isinstance(clearance_mm, (int, float)) and math.isfinite(clearance_mm)
                                         and 0 <= clearance_mm <= 50):
        raise CadgenError(f"--clearance must be 0..50 mm, got {clearance_mm}")
    fab = Fabrication()
    design = None
    here: Path | None = None
    if isinstance(source, Solution):
        mech, fab = source.mechanism, source.design.fabrication
    elif isinstance(source, (dict, Mechanism)):
        mech = validate_mechanism(source)
    else:
        path = Path(source)
        check_path_text(path, "input")
        if path.is_dir():
            path = path / "mechanism.json"
        if is_mechanism_file(path):
            mech = load_mechanism(path)
            here = path.parent if is_cadgen_output(path.parent) else None
        else:
            design, mech = _design(path), None
    name = design.name if design is not None else mech.name
    out_dir = check_target(Path(out) if out is not None else here or Path("outputs") / name)
    if design is not None:
        sol = solve(design, progress=progress)
        mech, fab = sol.mechanism, design.fabrication
    out_dir = prepare_folder(out_dir, "check output")
    solids: dict[str, Any] = {}
    if not any(p.kind == "base_plate" for p in mech.parts):
        # A mechanism as solved (a design, a Solution, a solve's mechanism.json) has no frame yet: the machine
        # checked is the one build makes, with its frame, stand and brackets.
        (progress or (lambda _m: None))("frame and stand ...")
        mech, solids = _framed(mech, fab, samples)
    (progress or (lambda _m: None))(f"checking {samples} crank angles ...")
    report = check_collisions(mech, fab, samples, clearance_mm, **solids)
    files = write_report(report, out_dir)
    return CheckResult(report, mech, out_dir, tuple(files))


def _framed(mech: Mechanism, fab: Any, samples: int) -> tuple[Mechanism, dict[str, Any]]:
    """The mechanism with its frame (as :func:`build` plans it), and its parts placed at ``samples`` crank
    angles with their meshes, for :func:`cadgen.collide.check_collisions`."""
    from cadgen.cad import part_instances
    from cadgen.collide import part_manifolds
    from cadgen.frame import apply_frame
    from solver.kinematics import simulate

    import numpy as np

    poses = simulate(mech, 2 * math.pi * np.arange(samples) / samples)
    inst = part_instances(mech, fab, poses)
    framed, inst, mans, _ = apply_frame(mech, fab, inst, part_manifolds(inst), poses)
    return framed, {"instances": inst, "manifolds": mans}


@dataclass(frozen=True, eq=False)
class CheckResult:
    """A collision check and where its report went.

    Attributes:
        report: The :class:`cadgen.collide.CollisionReport` (``ok``, ``collisions``, ``min_clearance_mm``, ...).
        mechanism: The mechanism checked.
        out_dir: The folder of collision.json/.md/.png.
        files: Those files.
    """

    report: Any
    mechanism: Mechanism
    out_dir: Path
    files: tuple[Path, ...]

    @property
    def ok(self) -> bool:
        """No two parts collide at any sampled angle."""
        return bool(self.report.ok)


def solve_document(design: Any, analysis: Any, fit: Any, timings: dict[str, float]) -> dict[str, Any]:
    """The ``cadgen solve --json`` document (fit figures per bone, summary, timings)."""
    import numpy as np

    from solver.harmonics import spectrum_shares

    chains = []
    rms = []
    for ch in fit.chains:
        bones = []
        for b in ch.bones:
            mod = b.module
            bones.append({
                "name": b.name,
                "joint": b.joint,
                "range_deg": b.range_deg,
                "fixed": b.fixed,
                "rms_deg": b.rms_deg,
                "max_deg": b.max_deg,
                "rms_continuous_deg": b.rms_continuous_deg,
                # What one four-bar cannot follow: the share of the angle's variance outside harmonic 1.
                "outside_h1": 1.0 - spectrum_shares(b.target)[0] if np.ptp(b.target) > 0 else 0.0,
                "module": None if mod is None else {
                    "b": mod.b, "c": mod.c, "g": mod.g, "h": mod.h, "branch": mod.branch,
                    "theta0": mod.theta0, "phi0": mod.phi0, "beta": mod.beta,
                    "turns": mod.turns, "turns_continuous": mod.turns_continuous,
                    "speed_ratio": mod.speed_ratio, "min_transmission_deg": mod.min_transmission_deg,
                },
            })
            if not b.fixed:
                rms.append((b.rms_deg, f"{ch.name} {b.name}"))
        chains.append({"name": ch.name, "plane": ch.plane, "status": ch.status.value, "message": ch.message,
                       "time_s": ch.time_s, "bones": bones})
    worst = max(rms) if rms else (float("nan"), "")
    return {
        "name": design.name,
        "design": str(design.path),
        "clip": str(design.bvh),
        "status": "ok" if fit.ok else "not_converged",
        "cycle": {"start": analysis.cycle.start, "end": analysis.cycle.end, "period_s": analysis.cycle.period_s,
                  "source": analysis.cycle.source},
        "chains": chains,
        "summary": {
            "modules": len(rms),
            "median_rms_deg": float(np.median([r for r, _ in rms])) if rms else None,
            "worst_rms_deg": worst[0] if rms else None,
            "worst_bone": worst[1],
        },
        "timings": timings,
    }
