"""``cadgen build``: from a mechanism to everything a maker needs, written atomically.

Outputs in the folder: ``assembly.step``, ``assembly.png``, ``assembly.glb``,
``viewer.html``, ``parts/*.dxf``, ``sheets/*.dxf`` (+ ``.png``), ``bom.csv``,
``mechanism.json``, ``preview.gif`` and ``fidelity/*.png`` (from a design),
``collision.*`` (unless the check is skipped), ``report.md``. The files are
written into a temporary folder beside the target and swapped in only when
everything succeeded, so a failed run leaves the previous outputs untouched.
"""

from __future__ import annotations

import csv
import os
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cadgen.cad import Fabrication, assembly_compound, laser_profiles
from cadgen.dxf import nest, render_sheet, write_part, write_sheet
from cadgen.mechfile import load_mechanism  # noqa: F401 - re-exported: build reads what solve wrote
from cadgen.gears import GearSpec, center_distance, contact_ratio
from cadgen.outdir import Staging, check_target
from parts_catalog import load_catalog
from solver.errors import InfeasibleDesignError
from solver.mechanism import dumps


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

            from solver.procs import die_with_parent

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


VIEWER_FRAMES = 36  # crank angles in the glTF animation (10 degrees apart; the viewer interpolates)


def _file_name(pid: str) -> str:
    return pid.replace("/", "_")


def bill_of_materials(mech: dict[str, Any], profiles: dict, fab: Fabrication) -> list[dict[str, Any]]:
    """Stock parts by catalogue id with quantities, laser parts by material, thickness and count."""
    cat = load_catalog(fab.catalog)
    sheet = mech["sheet"]
    stock: Counter = Counter()
    for p in mech["parts"]:
        if p.get("source") == "catalog" and p.get("catalog_id"):
            stock[(p["kind"], p["catalog_id"])] += int(p.get("quantity", 1))
    rows = []
    for (kind, cid), qty in sorted(stock.items()):
        rows.append({"item": cid, "kind": kind, "source": "catalog", "catalog_id": cid, "material": "",
                     "thickness_mm": "", "quantity": qty, "note": _describe(cat.get(cid))})
    for pid, prof in sorted(profiles.items()):
        rows.append({"item": pid, "kind": prof.kind, "source": "laser", "catalog_id": sheet["catalog_id"],
                     "material": sheet["material"], "thickness_mm": sheet["thickness_mm"], "quantity": 1,
                     "note": f"parts/{_file_name(pid)}.dxf"})
    return rows


def _describe(rec: Any) -> str:
    name = type(rec).__name__
    if name == "Pulley":
        return f"GT2 pulley {rec.teeth} teeth, bore {rec.bore_mm:g} mm"
    if name == "Belt":
        return f"GT2 closed belt {rec.pitch_length_mm:g} mm ({rec.teeth} teeth), {rec.width_mm:g} mm wide"
    if name == "Axle":
        return f"steel rod {rec.diameter_mm:g} mm, cut to length"
    if name == "Collar":
        return f"shaft collar, bore {rec.bore_mm:g} mm, {rec.set_screw} set screw"
    if name == "BevelGear":
        return f"mitre gear m{rec.module_mm:g} {rec.teeth} teeth (quantity counts gears)"
    return ""


def gear_pairs(mech: dict[str, Any], fab: Fabrication) -> list[dict[str, Any]]:
    """Every meshing pair: centre distance error and contact ratio."""
    parts = {p["id"]: p for p in mech["parts"]}
    out = []
    for j in mech["joints"]:
        if j["kind"] != "mesh":
            continue
        a, b = parts[j["parent"]], parts[j["child"]]
        sa = GearSpec(a["teeth"], a["module_mm"], a["thickness_mm"], fab.pressure_angle_deg, fab.backlash_mm)
        sb = GearSpec(b["teeth"], b["module_mm"], b["thickness_mm"], fab.pressure_angle_deg, fab.backlash_mm)
        pa, pb = parts[a["axle"]]["position_mm"], parts[b["axle"]]["position_mm"]
        actual = ((pa[0] - pb[0]) ** 2 + (pa[1] - pb[1]) ** 2) ** 0.5
        out.append({"pair": f"{a['id']} / {b['id']}", "teeth": [a["teeth"], b["teeth"]],
                    "center_mm": actual, "center_error_mm": actual - center_distance(sa, sb),
                    "contact_ratio": contact_ratio(sa, sb)})
    return out


def build_outputs(
    mech: dict[str, Any],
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
    try:
        cat = load_catalog(fab.catalog)
        sheet = cat.sheet(mech["sheet"]["catalog_id"])  # the mechanism's sheet: its thickness is the parts'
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
        rows = bill_of_materials(mech, profiles, fab)
        with open(tmp / "bom.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        (tmp / "mechanism.json").write_text(dumps(mech))

        def flat_outputs() -> dict[str, Any]:
            """DXF, sheets and the motion pictures: no solids needed, so they run beside the CAD work."""
            t = {}
            t0 = time.perf_counter()
            say("DXF parts and sheets ...")
            (tmp / "parts").mkdir()
            (tmp / "sheets").mkdir()
            for pid, prof in profiles.items():
                write_part(prof, tmp / "parts" / f"{_file_name(pid)}.dxf", fab.kerf_mm, fab.clearance_mm)
            sheets = nest(list(profiles.values()), sheet.width_mm, sheet.height_mm, 3.0, fab.kerf_mm,
                          fab.clearance_mm)
            for sh in sheets:
                p = tmp / "sheets" / f"sheet_{sh.index + 1}.dxf"
                write_sheet(sh, profiles, p, fab.kerf_mm, fab.clearance_mm)
                render_sheet(p, p.with_suffix(".png"), sh.width, sh.height)
            t["dxf_s"] = time.perf_counter() - t0
            visuals: list[str] = []
            if fit is not None:
                from cadgen.plots import plot_chain_fit
                from cadgen.preview import write_preview

                t0 = time.perf_counter()
                say("preview and fidelity plots ...")
                targets = {c.name: (c.bones[0].target, c.bones[1].target) for c in fit.chains}
                write_preview(mech, targets, tmp / "preview.gif", frames=18, fps=6)
                visuals.append("preview.gif")
                for c in fit.chains:
                    plot_chain_fit(c, fit.period_s, tmp / "fidelity" / f"{c.name}.png", dpi=80)
                    visuals.append(f"fidelity/{c.name}.png")
                t["preview_s"] = time.perf_counter() - t0
            return {"sheets": sheets, "visuals": visuals, "timings": t}

        flat = Background(flat_outputs)
        t0 = time.perf_counter()
        say(f"solids and assembly at crank angle {angle_deg:g} deg ...")
        # One set of solids serves the STEP (first angle), the picture and the collision check (the others).
        import math

        import numpy as np

        from cadgen.cad import Instance, part_instances, place
        from solver.kinematics import simulate

        check_angles = 2 * math.pi * np.arange(check_samples) / max(check_samples, 1)
        view_angles = 2 * math.pi * np.arange(VIEWER_FRAMES) / VIEWER_FRAMES
        poses = simulate(mech, np.concatenate([[math.radians(angle_deg)], check_angles, view_angles]))
        instances = part_instances(mech, fab, poses)
        placed = place(instances, 0)
        invalid = [p.id for p in placed if not p.solid.is_valid]
        if invalid:
            raise InfeasibleDesignError(f"invalid solids: {', '.join(invalid[:5])}")
        timings["solids_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        say("STEP ...")
        import build123d as bd

        bd.export_step(assembly_compound(mech["name"], placed), tmp / "assembly.step")
        timings["step_s"] = time.perf_counter() - t0
        from cadgen.collide import check_collisions, part_manifolds, write_report
        from cadgen.render import assembly_meshes, render_png

        t0 = time.perf_counter()
        say("meshes and assembly picture ...")
        manifolds = part_manifolds(instances)
        timings["tessellate_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        render_png(assembly_meshes(instances, manifolds, 0), tmp / "assembly.png",
                   title=f"{mech['name']}: crank angle {angle_deg:g} deg, {len(placed)} parts")
        timings["render_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        from cadgen.viewer import glb_bytes, write_viewer

        frames = 1 + check_samples + np.arange(VIEWER_FRAMES)
        glb = glb_bytes(mech["name"], instances, manifolds, frames)
        (tmp / "assembly.glb").write_bytes(glb)
        write_viewer(glb, tmp / "viewer.html", f"{mech['name']}: one crank turn")
        timings["gltf_s"] = time.perf_counter() - t0
        collision = None
        if check_samples > 0:
            t0 = time.perf_counter()
            say(f"collision check at {check_samples} crank angles ...")
            sampled = [Instance(i.id, i.limb, i.group, i.kind, i.solid, i.matrices[1:1 + check_samples], i.z_range,
                                i.axle)
                       for i in instances]
            collision = check_collisions(mech, fab, check_samples, instances=sampled, manifolds=manifolds)
            write_report(collision, tmp)
            timings["check_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        flat_done = flat.result()
        timings["wait_flat_s"] = time.perf_counter() - t0
        timings.update(flat_done["timings"])
        sheets = flat_done["sheets"]
        visuals = ["assembly.png"] + flat_done["visuals"]
        t0 = time.perf_counter()
        figures = {
            "parts": len(placed), "laser_parts": len(profiles), "sheets": len(sheets),
            "stock_items": sum(r["quantity"] for r in rows if r["source"] == "catalog"),
            "gear_pairs": pairs, "timings": timings, "visuals": visuals,
            "collision": None if collision is None else {
                "samples": collision.samples, "collisions": len(collision.collisions),
                "near_misses": len(collision.near_misses), "min_clearance_mm": collision.min_clearance_mm,
                "closest": collision.closest,
                "pairs": [(c.a, c.b) for c in collision.collisions[:20]]},
        }
        (tmp / "report.md").write_text(_report(mech, figures, rows, sheets, summary or {}))
        timings["report_s"] = time.perf_counter() - t0
        staging.commit()  # one atomic exchange: the old output until here, the new one after
        figures["out_dir"] = str(out_dir)
        return figures
    except BaseException:
        if flat is not None:
            flat.cancel()
        staging.__exit__(None, None, None)
        raise


def _report(mech: dict[str, Any], fig: dict[str, Any], bom: list[dict[str, Any]], sheets, summary: dict) -> str:  # noqa: ANN001
    lines = [f"# {mech['name']}: build report", ""]
    if "assembly.png" in fig.get("visuals", []):
        lines += ["The assembly at crank angle 0. To see it move, open [viewer.html](viewer.html) in a browser "
                  "(drag to turn, slider for the crank); `assembly.glb` opens in any glTF viewer, "
                  "`assembly.step` in FreeCAD.", "", "![assembly](assembly.png)", ""]
    if "preview.gif" in fig.get("visuals", []):
        lines += ["Mocap (grey) against the automaton (red), per limb in its plane, over one crank turn:", "",
                  "![preview](preview.gif)", ""]
    if summary.get("chains"):
        lines += ["## Fidelity (mocap vs mechanism, degrees, over one cycle)", "",
                  "| limb | bone | range | RMS (fit) | max | RMS (built) | m |", "|---|---|---|---|---|---|---|"]
        for ch in summary["chains"]:
            for b in ch["bones"]:
                if b["fixed"]:
                    lines.append(f"| {ch['name']} | {b['name']} | {b['range_deg']:.1f} | fixed | | | |")
                else:
                    lines.append(f"| {ch['name']} | {b['name']} | {b['range_deg']:.1f} | {b['rms_deg']:.2f} | "
                                 f"{b['max_deg']:.1f} | {b.get('rms_final_deg', float('nan')):.2f} | "
                                 f"{b['module']['turns']:+d} |")
        lines.append("")
        for v in fig.get("visuals", []):
            if v.startswith("fidelity/"):
                lines.append(f"![{v}]({v})")
        lines.append("")
    lines += ["## Layout", "", f"Scale {mech['layout']['scale_mm']:.2f} mm per mocap unit; sheet "
              f"{mech['sheet']['catalog_id']} ({mech['sheet']['material']}, {mech['sheet']['thickness_mm']:g} mm).", "",
              "| part | kind | size |", "|---|---|---|"]
    for p in mech["parts"]:
        if p["kind"] == "spur_gear":
            lines.append(f"| {p['id']} | gear | {p['teeth']} teeth, module {p['module_mm']:g} |")
        elif p["kind"] in ("crank_bar", "rocker_bar", "coupler_bar", "link_plate"):
            lines.append(f"| {p['id']} | {p['kind']} | {p['length_mm']:.2f} mm |")
        elif p["kind"] == "belt":
            lines.append(f"| {p['id']} | belt | {p['catalog_id']}, span {p['center_mm']:.1f} mm, "
                         f"slack {p['slack_teeth']:.2f} teeth |")
    lines += ["", "## Gear pairs", "", "| pair | teeth | centre mm | centre error mm | contact ratio |",
              "|---|---|---|---|---|"]
    for g in fig["gear_pairs"]:
        lines.append(f"| {g['pair']} | {g['teeth'][0]}/{g['teeth'][1]} | {g['center_mm']:.3f} | "
                     f"{g['center_error_mm']:.2e} | {g['contact_ratio']:.3f} |")
    lines += ["", "## Bill of materials", "", "| item | kind | source | quantity | note |", "|---|---|---|---|---|"]
    for r in bom:
        lines.append(f"| {r['item']} | {r['kind']} | {r['source']} | {r['quantity']} | {r['note']} |")
    lines += ["", f"## Sheets ({len(sheets)})", ""]
    for sh in sheets:
        lines.append(f"![sheet {sh.index + 1}](sheets/sheet_{sh.index + 1}.png)")
    lines += ["", "## Timings", "", "DXF/sheets and the preview run in a second process beside the solids, STEP, "
              "meshes, picture and check.", ""] + [f"- {k}: {v:.2f} s" for k, v in fig["timings"].items()]
    col = fig.get("collision")
    lines += ["", "## Collisions", ""]
    if col is None:
        lines.append("Not checked in this build (run `cadgen check` on this folder).")
    else:
        state = "none" if col["collisions"] == 0 else f"**{col['collisions']} colliding pairs**"
        closest = col.get("closest")
        where = "" if not closest else f" ({closest['a']} / {closest['b']}, " + (
            "fixed to each other)" if closest.get("fixed_relative") else f"at crank angle {closest['angle_deg']:.0f} deg)")
        lines += [f"At {col['samples']} crank angles: {state}; {col['near_misses']} near misses; smallest clearance "
                  f"{col['min_clearance_mm']:.2f} mm{where}. Details: [collision.md](collision.md).", "",
                  "![clearance over the crank angle](collision.png)"]
        lines += [f"- {a} x {b}" for a, b in col["pairs"]]
    return "\n".join(lines) + "\n"
