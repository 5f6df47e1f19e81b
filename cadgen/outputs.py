"""``cadgen build``: from a mechanism to everything a maker needs, written atomically.

:func:`build_outputs` composes the writers of :mod:`cadgen.writers` (one module per output) and owns
only the order, the timing and the swap of the folder (:class:`cadgen.outdir.Staging`).

Outputs in the folder: ``assembly.step``, ``assembly.png``, ``assembly.glb``,
``viewer.html``, ``parts/*.dxf``, ``sheets/*.dxf`` (+ ``.png``), ``bom.csv``,
``mechanism.json``, ``preview.gif`` and ``fidelity/*.png`` (from a design),
``collision.*`` (unless the check is skipped), ``report.md``. The files are
written into a temporary folder beside the target and swapped in only when
everything succeeded, so a failed run leaves the previous outputs untouched.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cadgen.cad import Fabrication, laser_profiles
from cadgen.gears import gear_pairs
from cadgen.outdir import Staging, check_target
from cadgen.writers.bom import bill_of_materials, rods_in_bom, sheets_in_bom, write_bom
from cadgen.writers.laser import write_laser
from cadgen.writers.pictures import write_assembly_png, write_motion
from cadgen.writers.report import write_report_md
from cadgen.writers.step import write_step
from cadgen_base.errors import InfeasibleDesignError
from parts_catalog import load_catalog
from solver.mechanism import Mechanism


class Background:
    """Run ``fn()`` in a forked child process beside the caller; :meth:`result` waits and re-raises.

    The child inherits everything already computed (no pickling of inputs) and writes its files into
    the same folder; only its small result comes back through a pipe. Where ``fork`` is unavailable
    (or ``CADGEN_SERIAL`` is set) ``fn`` simply runs here, first.
    """

    def __init__(self, fn: Callable[[], Any]) -> None:
        import multiprocessing as mp

        self._proc = None
        self._value: Any = None
        if "fork" not in mp.get_all_start_methods() or os.environ.get("CADGEN_SERIAL"):
            self._value = fn()
            return
        ctx = mp.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)

        parent = os.getpid()

        def run() -> None:
            import pickle
            import traceback

            from cadgen_base.procs import die_with_parent

            die_with_parent(parent)

            try:
                send.send(("ok", fn()))
            except BaseException as e:  # noqa: BLE001 - everything goes back to the parent
                try:
                    pickle.dumps(e)
                    send.send(("error", e))
                except Exception:  # noqa: BLE001 - an exception that does not pickle goes back as text
                    send.send(("text", "".join(traceback.format_exception(e))))

        self._proc = ctx.Process(target=run, daemon=True)
        self._proc.start()
        send.close()

    def result(self) -> Any:
        """The value ``fn`` returned (re-raising what it raised)."""
        if self._proc is None:
            return self._value
        try:
            kind, value = self._recv.recv()
        except EOFError:
            self._proc.join()
            raise RuntimeError(f"background step died (exit code {self._proc.exitcode})") from None
        self._proc.join()
        self._proc = None
        if kind == "error":
            raise value
        if kind == "text":
            raise RuntimeError(f"background step failed:\n{value}")
        self._value = value
        return value

    def cancel(self) -> None:
        """Stop the child if it is still running."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.join()
            self._proc = None


GUIDE_POSE = 1  # the guide's pictures: crank angle 0 (the first of the check's angles), as the timing is set
VIEWER_FRAMES = 36  # crank angles in the glTF animation (10 degrees apart; the viewer interpolates)


def build_outputs(
    mech: Mechanism,
    fab: Fabrication,
    out_dir: Path,
    angle_deg: float = 0.0,
    summary: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    check_samples: int = 90,
    fit: Any = None,
    staging: Staging | None = None,
) -> dict[str, Any]:
    """Write every output file for ``mech`` into ``out_dir`` (atomically).

    ``out_dir`` must be absent, empty or an earlier cadgen output (see :mod:`cadgen.outdir`); the files
    are written into a staging folder beside it and swapped in only when all succeeded.

    Args:
        staging: A staging folder already made for ``out_dir`` (the CLI makes it before the solve, so a
            bad ``--out`` fails at once); by default one is made here.

    Returns:
        Figures for the caller: counts, sheets, gear pairs, timings, paths.
    """
    say = progress or (lambda _m: None)
    timings: dict[str, float] = {}
    if staging is None:
        staging = Staging(check_target(Path(out_dir)))
    out_dir = staging.target
    tmp = staging.path
    flat: Background | None = None
    step: Background | None = None
    dxf: Background | None = None
    guide: Background | None = None
    try:
        cat = load_catalog(fab.catalog)
        sheet = cat.sheet(mech.sheet.catalog_id)  # the mechanism's sheet: its thickness is the parts'
        if fab.sheet is not None and fab.sheet != sheet.id:
            raise InfeasibleDesignError(f"the mechanism was solved for sheet {sheet.id}, not {fab.sheet}; solve again",
                                        field="fabrication.sheet")
        t0 = time.perf_counter()
        say("laser profiles and gears ...")
        profiles = laser_profiles(mech, fab)
        pairs = gear_pairs(mech, fab)
        bad = [p for p in pairs if p["contact_ratio"] <= 1.2]
        if bad:
            raise InfeasibleDesignError(f"gear pair {bad[0]['pair']} has contact ratio {bad[0]['contact_ratio']:.2f}"
                                        " (at most 1.2)")
        timings["profiles_s"] = time.perf_counter() - t0

        def motion_outputs() -> dict[str, Any]:
            """The motion pictures need no solids: they run beside the CAD work."""
            t0 = time.perf_counter()
            visuals: list[str] = []
            if fit is not None:
                say("preview and fidelity plots ...")
                visuals += write_motion(mech, fit, tmp)
            return {"visuals": visuals, "timings": {"preview_s": time.perf_counter() - t0}}

        flat = Background(motion_outputs)
        t0 = time.perf_counter()
        say(f"solids and assembly at crank angle {angle_deg:g} deg ...")
        # One set of solids serves the STEP (first angle), the picture and the collision check (the others).
        import math

        import numpy as np

        from cadgen.cad import frame_profiles, keys, part_instances, place
        from cadgen.collide import check_collisions, part_manifolds, write_report
        from solver.kinematics import simulate

        check_angles = 2 * math.pi * np.arange(check_samples) / max(check_samples, 1)
        view_angles = 2 * math.pi * np.arange(VIEWER_FRAMES) / VIEWER_FRAMES
        poses = simulate(mech, np.concatenate([[math.radians(angle_deg)], check_angles, view_angles]))
        instances = part_instances(mech, fab, poses)
        timings["solids_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        say("meshes ...")
        manifolds = part_manifolds(instances)
        timings["tessellate_s"] = time.perf_counter() - t0
        frame_plan = None
        if fab.frame:
            # The frame where the moving parts leave room for it; its plates and parts replace the loose plates.
            from cadgen.frame import apply_frame

            t0 = time.perf_counter()
            say("frame and stand ...")
            mech, instances, manifolds, frame_plan = apply_frame(mech, fab, instances, manifolds, poses)
            profiles = {**profiles, **frame_profiles(mech, fab)}
            timings["frame_s"] = time.perf_counter() - t0
        material = _check_strength(mech, profiles, fab)
        rows = bill_of_materials(mech, profiles, fab)
        (tmp / "mechanism.json").write_text(mech.dumps())

        def laser_outputs() -> dict[str, Any]:
            t0 = time.perf_counter()
            say("DXF parts and sheets ...")
            sheets = write_laser(profiles, sheet.width_mm, sheet.height_mm, fab, tmp, material=sheet.material,
                                 thickness_mm=sheet.thickness_mm)
            return {"sheets": sheets, "timings": {"dxf_s": time.perf_counter() - t0}}

        dxf = Background(laser_outputs)
        placed = place(instances, 0)
        # The rods as cut (lengths off the solids), packed into stock: the BOM buys rods, not axles.
        from cadgen.writers.cutlist import axle_cuts, cut_list, rods_needed, sleeve_ids, write_cut_list

        cuts = cut_list(axle_cuts(instances, keys(mech).d_shafts, sleeve_ids(mech, cat)), cat)
        write_cut_list(cuts, tmp / "cutlist.csv")
        rows = rods_in_bom(rows, rods_needed(cuts), cat)

        def step_output() -> dict[str, float]:
            t0 = time.perf_counter()
            # A solid is as valid placed as in its own frame: parts of one size share one, checked once (seconds
            # of OCC, so here beside the meshes and the check; an invalid one fails the build all the same).
            valid: dict[int, bool] = {}
            for i in instances:
                if id(i.solid) not in valid:
                    valid[id(i.solid)] = i.solid.is_valid
            invalid = [i.id for i in instances if not valid[id(i.solid)]]
            if invalid:
                raise InfeasibleDesignError(f"invalid solids: {', '.join(invalid[:5])}")
            write_step(mech.name, placed, tmp / "assembly.step")
            return {"step_s": time.perf_counter() - t0}

        # The STEP export (seconds of OCC) needs only the placed solids: a second child writes it while
        # this process meshes, draws and checks them.
        say("STEP ...")
        step = Background(step_output)
        # The assembly guide's steps (cheap, here: a part left without a step fails the build) and their
        # pictures (a few seconds of rasterising) in a child beside the meshes, picture and check.
        from cadgen.writers.guide import assembly_steps, placed_points, stacks, step_pictures

        steps = assembly_steps(mech, instances)

        def guide_pictures() -> dict[str, Any]:
            t0 = time.perf_counter()
            pictures = step_pictures(mech, instances, manifolds, steps, GUIDE_POSE)
            shafts = stacks(mech, instances, placed_points(instances, manifolds, GUIDE_POSE), steps, fab.catalog)
            return {"pictures": pictures, "stacks": shafts, "timings": {"guide_s": time.perf_counter() - t0}}

        guide = Background(guide_pictures)
        t0 = time.perf_counter()
        say("assembly picture and viewer ...")
        write_assembly_png(instances, manifolds, tmp / "assembly.png",
                           f"{mech.name}: crank angle {angle_deg:g} deg, {len(placed)} parts")
        timings["render_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        from cadgen.writers.viewer import glb_bytes, write_viewer

        frames = 1 + check_samples + np.arange(VIEWER_FRAMES)
        glb = glb_bytes(mech.name, instances, manifolds, frames)
        (tmp / "assembly.glb").write_bytes(glb)
        write_viewer(glb, tmp / "viewer.html", f"{mech.name}: one crank turn")
        timings["gltf_s"] = time.perf_counter() - t0
        collision = stat = None
        if check_samples > 0:
            t0 = time.perf_counter()
            say(f"collision check at {check_samples} crank angles ...")
            sampled = [dataclasses.replace(i, matrices=i.matrices[1:1 + check_samples]) for i in instances]
            collision = check_collisions(mech, fab, check_samples, instances=sampled, manifolds=manifolds)
            write_report(collision, tmp)
            from cadgen.statics import plot as plot_statics
            from cadgen.statics import statics

            stat = statics(mech, sampled, manifolds, mech.sheet.material, fab.catalog)
            plot_statics(stat, tmp / "statics.png")
            timings["check_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        timings.update(step.result())
        flat_done = flat.result()
        laser_done = dxf.result()
        timings["wait_s"] = time.perf_counter() - t0
        timings.update(flat_done["timings"])
        timings.update(laser_done["timings"])
        sheets = laser_done["sheets"]
        rows = sheets_in_bom(rows, sheet, len(sheets))
        write_bom(rows, tmp / "bom.csv")
        guide_done = guide.result()
        timings.update(guide_done["timings"])
        from cadgen.writers.dxf import fabrication_notes
        from cadgen.writers.guide import write_guide

        write_guide(tmp / "guide.html", mech, steps, guide_done["pictures"], guide_done["stacks"], rows, cuts,
                    len(sheets), fabrication_notes(fab.kerf_mm, sheet.material, sheet.thickness_mm),
                    cover=(tmp / "assembly.png").read_bytes(), kinds={i.id: i.kind for i in instances},
                    catalog=fab.catalog)
        visuals = ["assembly.png"] + flat_done["visuals"]
        t0 = time.perf_counter()
        from solver.mechanism.tension import tension_summary

        figures = {
            # Parts placed, and solids as the STEP holds them (a bond's two pins: one part, two solids).
            "parts": len(placed), "solids": sum(len(pl.solid.solids()) for pl in placed),
            "laser_parts": len(profiles), "sheets": len(sheets),
            "stock_items": sum(r["quantity"] for r in rows if r["source"] == "catalog" and r["kind"] != "sheet"),
            "cost": _cost(rows),
            "gear_pairs": pairs, "timings": timings, "visuals": visuals, "material": material,
            "guide": {"steps": len(steps), "parts": sum(len(st.parts) for st in steps)},
            "statics": None if stat is None else stat.to_dict(),
            "frame": None if frame_plan is None else {**frame_plan.to_dict(), "stands": _stands(mech, stat)},
            "tension": tension_summary(mech),
            "collision": None if collision is None else {
                "samples": collision.samples, "collisions": len(collision.collisions), "ok": collision.ok,
                "state": collision.state,
                "fits": len(collision.fits), "unsupported": len(collision.unsupported),
                "unrealised": len(collision.unrealised), "loose": len(collision.loose), "tilting": len(collision.tilting),
                "wobbly": len(collision.wobbly),
                "too_close": len(collision.too_close), "clearance_mm": collision.clearance_mm,
                "min_clearance_mm": collision.min_clearance_mm, "measured_to_mm": collision.measured_to_mm,
                "closest": collision.closest,
                "pairs": [(c.a, c.b) for c in collision.collisions[:20]]},
        }
        write_report_md(tmp / "report.md", mech, figures, rows, sheets, summary or {})
        timings["report_s"] = time.perf_counter() - t0
        staging.commit()  # one atomic exchange: the old output until here, the new one after
        figures["out_dir"] = str(out_dir)
        return figures
    except BaseException:
        for child in (flat, step, dxf, guide):
            if child is not None:
                child.cancel()
        staging.__exit__(None, None, None)
        raise


def _cost(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """What the bought rows cost at the catalogue's prices, and what has no price."""
    from cadgen.writers.bom import total_cost

    eur, unpriced = total_cost(rows)
    return {"eur": round(eur, 2), "unpriced": unpriced}


def _stands(mech: Mechanism, stat: Any) -> bool | None:
    """Whether the centre of mass stays over the base plate at every sampled angle (None: no base or statics)."""
    from solver.mechanism import BasePlate

    base = next(mech.parts_of(BasePlate), None)
    if base is None or stat is None:
        return None
    import numpy as np

    c = np.asarray(base.corner_mm, dtype=float)
    x, y = np.asarray(base.x_dir, dtype=float), np.asarray(mech.crank.axis, dtype=float)
    rel = np.asarray(stat.com_mm, dtype=float) - c
    u, v = rel @ x, rel @ y
    return bool(((u > 0) & (u < base.size_mm[0]) & (v > 0) & (v < base.size_mm[1])).all())


def _check_strength(mech: Any, profiles: dict, fab: Fabrication) -> dict[str, Any]:
    """The thinnest wall and tooth tip of the laser parts; a part weaker than the settings is refused."""
    from cadgen.material import strengths
    from solver.mechanism import SpurGear

    gears = {p.id: (p.teeth, p.module_mm * (p.teeth + 2) / 2) for p in mech.parts_of(SpurGear)}
    st = strengths(profiles, gears, fab)
    walls = [s for s in st if s.wall_mm is not None]
    tips = [s for s in st if s.tip_mm is not None]
    wall = min(walls, key=lambda s: s.wall_mm) if walls else None
    tip = min(tips, key=lambda s: s.tip_mm) if tips else None
    if wall is not None and wall.wall_mm < fab.min_wall_mm - 1e-6:
        raise InfeasibleDesignError(f"{wall.part} has {wall.wall_mm:.2f} mm of wood round a hole, less than "
                                    f"fabrication.min_wall_mm = {fab.min_wall_mm:g} mm (wider bars or plates, "
                                    "or a smaller pin, would keep it)", field="fabrication.min_wall_mm")
    if tip is not None and tip.tip_mm < fab.min_tooth_tip_mm - 1e-6:
        g = mech.part(tip.part)
        raise InfeasibleDesignError(f"{tip.part} ({g.teeth} teeth, module {g.module_mm:g}) has a {tip.tip_mm:.2f} mm "
                                    f"tooth tip, less than fabrication.min_tooth_tip_mm = {fab.min_tooth_tip_mm:g} mm"
                                    "; a larger fabrication.gear_module_mm makes stronger teeth",
                                    field="fabrication.gear_module_mm")
    return {"thinnest_wall_mm": None if wall is None else wall.wall_mm, "thinnest_wall_part": wall and wall.part,
            "smallest_tooth_tip_mm": None if tip is None else tip.tip_mm, "smallest_tooth_tip_gear": tip and tip.part}
