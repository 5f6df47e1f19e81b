"""The ``cadgen`` command line: parse, call, report, exit code.

Exit codes: 0 success, 1 the work ran but its result fails a check (used by
later commands such as ``check``), 2 bad input or usage (one line on stderr,
never a traceback), 3 a bug in cadgen (one line; ``CADGEN_DEBUG=1`` shows the
traceback), 130/143 interrupted or terminated (staging folders and workers
are cleaned up).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

from cadgen_base.errors import CadgenError
from cadgen_base.jsonsafe import dumps as strict_json

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_BUG = 0, 1, 2, 3


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        if len(a) > 12 or len(b) > 12:
            raise ValueError(text)
        return int(a), int(b)
    except ValueError:
        shown = text if len(text) <= 30 else text[:30] + "..."
        raise argparse.ArgumentTypeError(f"expected START:END frame numbers, got {shown!r}") from None


def _add_analyze(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        help="read a BVH clip and show each limb's plane, bone angles, cycle and planarity",
        description=(
            "Read a BVH motion-capture clip, find its arms and legs, cut one motion cycle, "
            "fit each limb's plane (snapped to sagittal, coronal or transverse) and report per bone "
            "the angle range, whether it is fixed and its dominant frequency, and the planarity "
            "score Mp per limb and for the clip."
        ),
        epilog="example: cadgen analyze examples/clips/07_01.bvh --plot outputs/07_01_angles.png",
    )
    p.add_argument("clip", type=Path, help="the BVH file")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="write a PNG of each bone's angle over the cycle")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of the table")
    p.add_argument("--frames", type=_frames, metavar="START:END",
                   help="use this cycle (file frames; END is the frame that closes it) instead of finding one")
    p.add_argument("--fixed-threshold", type=float, default=None, metavar="RAD",
                   help="bones whose range is below this are fixed (default 0.35 rad)")
    p.set_defaults(func=_cmd_analyze)


def _cmd_analyze(args: argparse.Namespace) -> int:
    from solver.analysis import DEFAULT_FIXED_THRESHOLD_RAD, AnalysisOptions, analyze
    from solver.bvh import read_bvh
    from solver.harmonics import harmonic_analysis

    from cadgen.outdir import check_path_text

    if args.plot is not None:
        check_path_text(args.plot, "--plot")
    clip = read_bvh(args.clip)
    threshold = DEFAULT_FIXED_THRESHOLD_RAD if args.fixed_threshold is None else args.fixed_threshold
    if not (math.isfinite(threshold) and threshold >= 0):
        raise CadgenError(f"--fixed-threshold must be a non-negative number, got {threshold}")
    result = analyze(clip, AnalysisOptions(frames=args.frames, fixed_threshold_rad=threshold, source="--frames"))
    harmonics = harmonic_analysis(result)
    plot_path = None
    if args.plot is not None:
        from cadgen.plots import plot_bone_angles

        try:
            plot_path = plot_bone_angles(result, args.plot)
        except (OSError, ValueError) as exc:
            raise CadgenError(f"cannot write the plot ({getattr(exc, 'strerror', None) or exc})",
                              file=args.plot) from None
    if args.json:
        doc = result.to_dict()
        doc["harmonics"] = harmonics.to_dict()
        if plot_path is not None:
            doc["plot"] = str(plot_path)
        print(strict_json(doc))
    else:
        print(format_analysis(result))
        print("")
        print(format_harmonics(harmonics))
        if plot_path is not None:
            print(f"\nplot written to {plot_path}")
    return EXIT_OK


def format_analysis(result) -> str:  # noqa: ANN001 - MotionAnalysis, imported lazily
    """The human-readable analysis table."""
    c = result.cycle
    fps = 1.0 / result.frame_time
    lines = [f"clip      {result.clip}  ({result.frames} frames at {fps:.4g} fps)"]
    if result.skipped_frames:
        lines.append(f"skipped   frame(s) {', '.join(map(str, result.skipped_frames))}: reference pose, not motion")
    how = {"auto": "found by autocorrelation", "design": "given", "whole": "no cycle found, whole clip"}[c.source]
    corr = "" if math.isnan(c.correlation) else f", autocorrelation {c.correlation:.2f}"
    lines.append(
        f"cycle     frames {c.start}..{c.end} ({c.period_frames} frames, {c.period_s:.3f} s; {how}), "
        f"closure error {c.closure_deg:.2f} deg RMS{corr}"
    )
    lines.append(f"Mp        {result.mp:.1f} (smallest limb score; status: {result.status.value})")
    lines.append("")
    header = f"{'limb':<10} {'plane':<10} {'off':>5} {'Mp':>6} {'resid':>6}  {'bone':<10} {'joint':<22} {'range':>7} {'fixed':>5} {'dominant':>16}"
    lines.append(header)
    lines.append("-" * len(header))
    for ch in result.chains:
        for k, b in enumerate(ch.bones):
            left = (
                f"{ch.name:<10} {ch.plane:<10} {ch.snap_deg:>4.0f}° {ch.mp:>6.1f} {ch.residual:>6.3f}"
                if k == 0
                else " " * 41
            )
            dom = f"{b.dominant_harmonic}x/cycle {b.dominant_freq_hz:.2f} Hz"
            lines.append(
                f"{left}  {b.name:<10} {b.joint[:22]:<22} {b.range_deg:>6.1f}° {'yes' if b.fixed else 'no':>5} {dom:>16}"
            )
    lines.append("")
    lines.append(
        "off: angle between the limb's best plane and the snapped plane; resid: RMS distance of the bone paths "
        "from their least-squares plane, in bone lengths; range: bone angle relative to its parent over the cycle."
    )
    for w in result.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def format_harmonics(h) -> str:  # noqa: ANN001 - HarmonicAnalysis, imported lazily
    """Per joint: the share of its angle in each harmonic and what one four-bar can reach at best."""
    header = (f"{'limb':<10} {'bone':<10} {'rms':>6}  {'h1':>4} {'h2':>4} {'h3':>4} {'h4+':>4}  {'sinusoid':>8} "
              f"{'four-bar':>8} {'turns':>5}")
    lines = ["harmonics of each joint's angle (share of its variance) and the RMS error one module leaves at best",
             header, "-" * len(header)]
    for j in h.joints:
        shares = " ".join(f"{x:>4.2f}" for x in j.shares)
        fb = "fixed" if j.fourbar_rms_deg is None else f"{j.fourbar_rms_deg:.1f}°"
        turns = "" if j.fourbar_turns is None else f"{j.fourbar_turns:+d}"
        flag = "  needs more" if j.needs_more else ""
        lines.append(f"{j.limb:<10} {j.bone:<10} {j.rms_deg:>5.1f}°  {shares}  {j.sinusoid_rms_deg:>7.1f}° "
                     f"{fb:>8} {turns:>5}{flag}")
    lines += ["", "rms: the angle's RMS about its mean; sinusoid: what the best single harmonic leaves; four-bar: "
              "what the best single four-bar at a uniform whole speed (turns per cycle) leaves, its chain ignored "
              f"(the solve's figure is the real one). \"needs more\": above {h.need_more_deg:g} deg, one four-bar "
              "per joint cannot replay it that well."]
    return "\n".join(lines)


def _add_solve(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "solve",
        help="fit a chain of oscillation modules (four-bar, gears, belt) to every limb of a design",
        description=(
            "Read a design file, analyse its clip and fit, for every limb, the oscillation modules "
            "(crank-rocker four-bars with gears and belts, whole crank turns per cycle) whose links best "
            "replay the bone angles. Prints per bone the range, RMS and max error (degrees) and m_i, the "
            "module's crank turns per cycle. Exit code 1 if a limb's optimiser did not converge."
        ),
        epilog="example: cadgen solve examples/walker/design.json --plot outputs/walker",
    )
    p.add_argument("design", type=Path, help="the design file (design.json)")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of the table")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write one PNG per limb (mocap vs mechanism angles)")
    p.add_argument("--out", type=Path, metavar="DIR", help="where mechanism.json goes (default outputs/<name>/)")
    p.add_argument("--no-layout", action="store_true", help="stop after the motion fit (no layout, no mechanism.json)")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.set_defaults(func=_cmd_solve)


def _progress(args: argparse.Namespace) -> Callable[[str], None]:
    def progress(msg: str) -> None:
        if not getattr(args, "quiet", False):
            print(f"cadgen: {msg}", file=sys.stderr, flush=True)

    return progress


def _cmd_solve(args: argparse.Namespace) -> int:
    import time

    from cadgen.api import solve
    from cadgen.design import load_design
    from cadgen.outdir import check_path_text, check_target, prepare_folder, write_atomic
    from solver.mechanism import dumps

    design = load_design(args.design)
    out_dir = None
    if not args.no_layout:
        out_dir = check_target(args.out if args.out is not None else Path("outputs") / design.name)
    if args.plot is not None:
        check_path_text(args.plot, "--plot")
    sol = solve(design, progress=_progress(args), layout=not args.no_layout)
    timings = dict(sol.timings)
    mech_path = None
    if sol.mechanism is not None:
        out_dir = prepare_folder(out_dir, "solve output")
        mech_path = out_dir / "mechanism.json"
        write_atomic(mech_path, dumps(sol.mechanism))
    plots = []
    if args.plot is not None:
        from cadgen.plots import plot_chain_fit

        t0 = time.perf_counter()
        for chain in sol.fit.chains:
            plots.append(str(plot_chain_fit(chain, sol.fit.period_s, args.plot / f"{design.name}_{chain.name}.png")))
        timings["plot_s"] = time.perf_counter() - t0
    doc = sol.summary
    doc["timings"] = timings
    if sol.layout is not None:
        doc["layout"] = layout_document(sol.layout, sol.mechanism, sol.final)
        doc["mechanism"] = str(mech_path)
    if plots:
        doc["plots"] = plots
    if args.json:
        print(strict_json(doc))
    else:
        print(format_solve(doc))
    return EXIT_OK if sol.ok else EXIT_FAILED


def _add_check(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check",
        help="check that no two parts collide over a crank turn (manifold3d)",
        description=(
            "Move every part of a built mechanism through one crank turn and test every pair that is not meant "
            "to touch. Writes collision.json, collision.md and collision.png next to the mechanism. Exit code 0 "
            "when clear, 1 when anything collides, 2 on bad input."
        ),
        epilog="example: cadgen check outputs/walker",
    )
    p.add_argument("input", type=Path, help="design.json, mechanism.json, or an output folder holding one")
    p.add_argument("--samples", type=int, default=360, help="crank angles over one turn (default 360)")
    p.add_argument("--clearance", type=float, default=None, metavar="MM",
                   help="least room between parts in relative motion; closer pairs fail "
                        "(default: the mechanism's layout.clearance_mm, 1 mm unless the design sets it)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="where collision.* go (default: beside the mechanism if that folder is a cadgen output, "
                        "else outputs/<name>/)")
    p.add_argument("--json", action="store_true", help="print collision.json")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.set_defaults(func=_cmd_check)


def _cmd_check(args: argparse.Namespace) -> int:
    from cadgen.api import check

    res = check(args.input, samples=args.samples, clearance_mm=args.clearance, out=args.out,
                progress=_progress(args))
    report, mech = res.report, res.mechanism
    if args.json:
        print(strict_json(report.to_dict(), indent=1))
    else:
        print(f"{mech.name}: {report.state} at {report.samples} crank angles ({len(report.fits)} fits verified, "
              f"{report.pairs_checked} pairs, "
              f"{report.pairs_after_broad_phase} after the broad phase, {report.time_s:.1f} s); "
              f"smallest clearance {report.clearance_text}")
        if report.closest:
            c = report.closest
            print(f"  closest: {c['a']} / {c['b']} " + ("(fixed to each other: the same at every angle)"
                                                        if c.get("fixed_relative") else
                                                        f"at crank angle {c['angle_deg']:.0f} deg"))
        for c in report.collisions[:10]:
            print(f"  {c.a} x {c.b}{f' ({c.fit} fit)' if c.fit else ''}: {len(c.angles_deg)} angles, "
                  f"depth {c.max_depth_mm:.2f} mm")
        for u in report.unsupported[:10]:
            print(f"  {u['a']} in {u['b']} ({u['kind']}): only {u['support']:.0%} of the holder round it")
        for u in report.unrealised[:10]:
            print(f"  {u['joint']} {u['parent']} -> {u['child']}: {u['why']}")
        for u in report.tilting[:10]:
            print(f"  {u['axle']} could tilt: {u['why']}")
        if report.loose:
            print(f"  not held to the stand: {', '.join(report.loose[:10])}"
                  + (f" and {len(report.loose) - 10} more" if len(report.loose) > 10 else ""))
        if report.wobbly:
            print(f"  hung on one axis (could swing): {', '.join(report.wobbly[:10])}")
        if len(report.collisions) > 10:
            print(f"  ... {len(report.collisions) - 10} more in {res.files[1]}")
        print(f"report: {res.files[1]}")
    return EXIT_OK if report.ok else EXIT_FAILED


def _add_build(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "build",
        help="make everything a maker needs: STEP assembly, laser DXF (parts and sheets), bill of parts, "
             "pictures, browser viewer, report",
        description=(
            "From a design file (analysed, fitted and laid out first) or a solved mechanism.json, write "
            "assembly.step, assembly.png, assembly.glb + viewer.html, parts/*.dxf, sheets/*.dxf (+ PNG), "
            "bom.csv, guide.html, mechanism.json, preview.gif and fidelity/*.png (from a design), the collision check "
            "and report.md into outputs/<name>/ (or --out DIR). Files are swapped in only when all succeeded."
        ),
        epilog="example: cadgen build examples/walker/design.json",
    )
    p.add_argument("input", type=Path, help="design.json, or a mechanism.json from 'cadgen solve'")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default outputs/<name>/)")
    p.add_argument("--angle", type=float, default=0.0, metavar="DEG", help="crank angle of the STEP assembly (default 0)")
    p.add_argument("--check-samples", type=int, default=90, metavar="N",
                   help="crank angles of the collision check run by build (default 90; 0 skips it; "
                        "'cadgen check' uses 360)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.set_defaults(func=_cmd_build)


def _cmd_build(args: argparse.Namespace) -> int:
    from cadgen.api import build

    res = build(args.input, args.out, angle_deg=args.angle, check_samples=args.check_samples,
                progress=_progress(args))
    fig, timings, s = res.figures, res.figures["timings"], res.figures.get("summary", {})
    if args.json:
        print(strict_json(fig))
        return EXIT_OK if res.ok else EXIT_FAILED
    out = res.out_dir
    print(f"built {res.mechanism.name} in {timings['total_s']:.1f} s -> {out}/")
    print(f"  assembly.step      {fig['solids']} solids, {fig['parts']} parts (open in FreeCAD)")
    if fig.get("statics"):
        st = fig["statics"]
        print(f"  statics            {st['mass_kg'] * 1000:.0f} g; peak crank torque "
              f"{st['peak_crank_torque_nmm']:.0f} N mm (statics.png)")
    fr = fig.get("frame")
    if fr:
        stand = (f"stands on the base by {', '.join(fr['feet'])}" if fr["feet"] else "no stand")
        print(f"  frame              {fr['status']}: {len(fr['rods'])} tie rods through {len(fr['plates'])} body "
              f"plates, {stand}" + (f"; {', '.join(fr['posts'])} on two posts each from the base" if fr.get("posts") else "")
              + (f"; {', '.join(fr['braced'])} braced (its two plates tied by two rods)" if fr.get("braced") else "")
              + f"; {len(fr.get('bearings', []))} body axles in two plates"
              + (f", {len(fr['bushed'])} axles in a bushing" if fr.get("bushed") else "")
              + (f", {len(fr['single'])} in one plate only" if fr.get("single") else "")
              + (f"; {fr['notes'][0]}" if fr["notes"] else ""))
    ten = fig.get("tension")
    if ten and ten["belts"]:
        slots = [r["slot_mm"] for r in ten["belts"] if r["idler"]]
        print(f"  belts              {ten['tensioned']} of {len(ten['belts'])} tensioned by an idler on a stud in a slot"
              + (f" ({min(slots):.1f}-{max(slots):.1f} mm of travel)" if slots else "")
              + (f"; no room for one beside {', '.join(ten['untensioned'])}" if ten["untensioned"] else ""))
    print("  cutlist.csv        rod cuts and the stock rods they come from")
    print(f"  parts/*.dxf        {fig['laser_parts']} laser parts; sheets/*.dxf: {fig['sheets']} sheet(s), PNG beside each")
    cost = fig.get("cost") or {"eur": 0.0, "unpriced": []}
    print(f"  bom.csv            {fig['stock_items']} stock items + {fig['laser_parts']} laser parts; bought items "
          f"{cost['eur']:.2f} EUR at catalogue prices" + (f" ({len(cost['unpriced'])} unpriced)" if cost["unpriced"] else ""))
    if fig.get("guide"):
        print(f"  guide.html         assembly guide: {fig['guide']['steps']} steps with pictures, layer order along "
              "every axle, checks, shopping list")
    print("  report.md          fidelity, layout, gear pairs, BOM, sheets, collisions, with the pictures:")
    print("  pictures           " + ", ".join(v for v in fig.get("visuals", []) if not v.startswith("fidelity/")) +
          (", fidelity/*.png" if any(v.startswith("fidelity/") for v in fig.get("visuals", [])) else ""))
    print("  viewer.html        the assembly turning (open in a browser); assembly.glb for any glTF viewer")
    if s.get("modules"):
        built = "final_median_rms_deg" in s  # as built (cam modules where chosen), else the motion fit's
        key = "final_" if built else ""
        print(f"  fidelity           {s['modules']} modules; bone RMS median {s[key + 'median_rms_deg']:.2f} deg, "
              f"worst {s[key + 'worst_rms_deg']:.2f} deg ({s[key + 'worst_bone']})" + (" as built" if built else ""))
    co = fig.get("codesign")
    if co:
        print(f"  joint optimisation {codesign_line(co)}")
    worst_cr = min(g["contact_ratio"] for g in fig["gear_pairs"]) if fig["gear_pairs"] else float("nan")
    print(f"  gears              {len(fig['gear_pairs'])} pairs, smallest contact ratio {worst_cr:.2f}")
    col = fig["collision"]
    if col is None:
        print(f"  collisions         not checked (--check-samples 0); run: cadgen check {out}")
        return EXIT_OK
    from cadgen.collide import clearance_text

    state = col["state"] if col["ok"] else f"{col['state']} (see collision.md)"
    print(f"  assembly check     {state} at {col['samples']} crank angles, {col['fits']} fits verified; "
          f"smallest clearance {clearance_text(col['min_clearance_mm'], col['measured_to_mm'])}")
    return EXIT_OK if res.ok else EXIT_FAILED


def codesign_line(co: dict) -> str:
    """One line on the joint motion and layout optimisation (its ``to_json`` document)."""
    rounds = co["rounds"]
    if co["status"] == "off":
        return "off (fit.codesign): the fit, then the layout, once"
    first, kept = rounds[0], [r for r in rounds if r["kept"]][-1]
    if kept is first:
        tried = rounds[1:]
        if not tried:
            return "nothing to try: no cam module that lacked room found it on a link up to twice as long (or a root gear D_1 twice as far out)"
        return f"round {tried[0]['round']} not kept ({tried[0]['note']})"
    return (f"round {kept['round']} kept: {kept['note']}; scale {first['scale_mm']:.2f} -> {kept['scale_mm']:.2f} mm "
            f"per unit, cams on {', '.join(kept['cams']) or 'none'}, bone RMS summed {first['rms_sum_deg']:.1f} -> "
            f"{kept['rms_sum_deg']:.1f} deg, layout energy {first['layout_energy']:.1f} -> "
            f"{kept['layout_energy']:.1f}")


def layout_document(layout, mech, final) -> dict:  # noqa: ANN001
    """The ``"layout"`` part of ``cadgen solve --json``."""
    from solver.mechanism import Belt, CouplerBar, CrankBar, FourBar, Pulley, RockerBar, SpurGear

    gears, bars, pulleys, belts = [], [], [], []
    for p in mech.parts:
        if isinstance(p, SpurGear):
            gears.append({"id": p.id, "teeth": p.teeth, "module_mm": p.module_mm})
        elif isinstance(p, (CrankBar, RockerBar, CouplerBar)):
            bars.append({"id": p.id, "kind": p.kind, "length_mm": p.length_mm})
        elif isinstance(p, Pulley):
            pulleys.append({"id": p.id, "catalog_id": p.catalog_id, "teeth": p.teeth})
        elif isinstance(p, Belt):
            belts.append({"id": p.id, "catalog_id": p.catalog_id, "slack_teeth": p.slack_teeth,
                          "center_mm": p.center_mm})
    for j in mech.joints_of(FourBar):
        bars.append({"id": j.parent.rsplit("/", 1)[0] + "/ground", "kind": "ground_bar", "length_mm": j.bars_mm[2]})
    limbs = []
    for lb in layout.limbs:
        limbs.append({"name": lb.name, "plane": lb.plane, "link_mm": list(lb.link_mm), "bone_mm": list(lb.bone_mm),
                      "joint_mm": list(lb.joint_mm), "bevel": lb.bevel, "shoulder_plate": lb.shoulder_plate,
                      "root_direction_deg": lb.root_direction_deg,
                      "modules": [{"bone": m.bone, "teeth": m.teeth, "scale_mm": m.scale_mm,
                                   "bars_mm": list(m.bars_mm), "turns": m.turns} for m in lb.modules]})
    return {
        "status": layout.status.value, "scale_mm": layout.scale_mm, "crank_mm": list(layout.crank_mm),
        "energy": layout.energy, "variables": layout.variables, "binaries": layout.binaries,
        "constraints": layout.constraints, "time_s": layout.time_s,
        "gears": gears, "bars": bars, "pulleys": pulleys, "belts": belts, "limbs": limbs,
        "fidelity_final": {limb: {bone: {"rms_deg": v} for bone, v in bones.items()} for limb, bones in final.items()},
        "cams": [{"limb": lb.name, "bone": bone, **vars(cf), "teeth_d": cf.teeth_d} for lb in mech.limbs
                 for bone, cf in (lb.cams or {}).items()],
    }


def format_layout(lay: dict) -> list[str]:
    """The layout table lines."""
    lines = ["", f"layout    scale {lay['scale_mm']:.2f} mm per mocap unit; MIP {lay['variables']} variables "
                 f"({lay['binaries']} binary), {lay['constraints']} constraints, {lay['time_s']:.2f} s, "
                 f"{lay['status']}"]
    e = lay["energy"]
    lines.append(f"energy    proportions {e['proportions_mm']:.2f} mm, symmetry {e['symmetry_mm']:.2f} mm, "
                 f"belt slack {e['belt_slack_teeth']:.2f} teeth, size {e['size_cm']:.1f} cm")
    belts = {b["id"]: b for b in lay["belts"]}
    pulleys = {p["id"]: p for p in lay["pulleys"]}
    header = f"{'limb':<10} {'bone':<10} {'teeth':>5} {'crank':>6} {'rocker':>6} {'ground':>6} {'coupler':>7} {'link':>6}"
    lines += ["", header + "   (mm)", "-" * (len(header) + 7)]
    for lb in lay["limbs"]:
        for k, m in enumerate(lb["modules"]):
            b = m["bars_mm"]
            idx = 0 if m["bone"] in ("upper_arm", "thigh") else 1
            lines.append(f"{lb['name'] if k == 0 else '':<10} {m['bone']:<10} {m['teeth']:>5} {b[0]:>6.1f} {b[1]:>6.1f} "
                         f"{b[2]:>6.1f} {b[3]:>7.1f} {lb['link_mm'][idx]:>6.1f}")
        extra = []
        if lb["bevel"]:
            extra.append(f"bevel {lb['bevel']}")
        if lb["shoulder_plate"]:
            extra.append("shoulder plate")
        for key, label in ((f"{lb['name']}/m1/Q", "belt Q1"), (f"{lb['name']}/drive/belt", "drive")):
            if key in belts:
                bt = belts[key]
                pa = [p for p in pulleys.values() if p["id"].startswith(key.rsplit("/", 1)[0] + "/")]
                teeth = ":".join(str(p["teeth"]) for p in sorted(pa, key=lambda p: p["id"]))
                extra.append(f"{label} {bt['catalog_id']} (pulleys {teeth}, span {bt['center_mm']:.1f} mm, "
                             f"slack {bt['slack_teeth']:.2f} teeth)")
        for c in lay.get("cams", []):
            if c["limb"] == lb["name"]:
                extra.append(f"{c['bone']}: cam module instead (gears D {c['teeth_d']} : A "
                             f"{c['teeth_a']}, knee {c['teeth_k']} : follower "
                             f"{c['teeth_f']}, arm {c['arm_mm']:.0f} mm, track radius {c['radius_mm']:.1f} mm, pressure "
                             f"angle {c['max_pressure_deg']:.0f} deg): {c['rms_deg']:.2f} deg RMS, the four-bar "
                             f"{c['fourbar_rms_deg']:.2f}, {c['parts_added']} parts more")
        for x in extra:
            lines.append(f"{'':<10} {x}")
    return lines


def format_solve(doc: dict) -> str:
    """The human-readable fidelity table of ``cadgen solve``."""
    c = doc["cycle"]
    lines = [f"design    {doc['design']}  (clip {doc['clip']})",
             f"cycle     frames {c['start']}..{c['end']} ({c['period_s']:.3f} s = one hand-crank turn)", ""]
    final = "layout" in doc
    header = (f"{'limb':<10} {'plane':<10} {'bone':<10} {'range':>7} {'RMS':>7} {'max':>7} {'m_i':>4} "
              + (f"{'final':>7} " if final else "") + f"{'status':<14}")
    lines += [header, "-" * len(header)]
    for ch in doc["chains"]:
        for k, b in enumerate(ch["bones"]):
            left = f"{ch['name']:<10} {ch['plane']:<10}" if k == 0 else " " * 21
            m = f"{b['module']['turns']:+d}" if b["module"] else "-"
            status = ch["status"] if k == 0 else ""
            rms = "fixed" if b["fixed"] else f"{b['rms_deg']:.2f}°"
            mx = "" if b["fixed"] else f"{b['max_deg']:.1f}°"
            fin = ("" if not final else (f"{'':>7} " if b["fixed"] else f"{b['rms_final_deg']:>6.2f}° "))
            lines.append(f"{left} {b['name']:<10} {b['range_deg']:>6.1f}° {rms:>7} {mx:>7} {m:>4} {fin}{status:<14}")
        if ch["message"]:
            lines.append(f"{'':<21} optimiser: {ch['message']}")
    s = doc["summary"]
    lines.append("")
    if s["modules"]:
        lines.append(f"{s['modules']} modules; bone RMS error median {s['median_rms_deg']:.2f}°, "
                     f"worst {s['worst_rms_deg']:.2f}° ({s['worst_bone']})")
        if "final_median_rms_deg" in s:
            lines.append(f"as built: bone RMS median {s['final_median_rms_deg']:.2f}°, "
                         f"worst {s['final_worst_rms_deg']:.2f}° ({s['final_worst_bone']})")
    if doc.get("codesign"):
        lines.append(f"joint optimisation: {codesign_line(doc['codesign'])}")
    if final:
        lines += format_layout(doc["layout"])
        lines.append("")
        lines.append(f"mechanism written to {doc['mechanism']}")
    t = doc["timings"]
    lines.append("time      " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in t.items()))
    lines.append("m_i: input-crank turns per cycle relative to the parent link (sign: sense of rotation); "
                 "errors are mocap minus mechanism angle, relative to the parent bone, over one cycle; "
                 "final: the built mechanism (whole teeth, stock pulleys, bars cut to 0.01 mm).")
    for p in doc.get("plots", []):
        lines.append(f"plot written to {p}")
    return "\n".join(lines)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line (like every other error) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        text = " ".join(message.split())
        text = text if len(text) <= 300 else text[:297] + "..."
        print(f"cadgen: error: {self.prog}: {text} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def _add_survey(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "survey",
        help="rank every clip of a mocap library by how well it makes an automaton (Dask, local or cluster)",
        description=(
            "Put every BVH file under the paths (folders searched recursively) through a stage (analyze: cycle, "
            "planes, Mp; solve: also the motion fit and layout, with fidelity figures; build: also the parts and "
            "the collision check, into OUT/builds/), one Dask task per clip, and write survey.csv, survey.json and "
            "survey.html into OUT. Results are cached in OUT/cache by clip content and settings: an interrupted "
            "survey resumes, a repeated one recomputes nothing. A clip that fails is a row with its reason."
        ),
        epilog="example: cadgen survey examples/clips --labels examples/clips/labels.csv --out outputs/survey",
    )
    p.add_argument("paths", type=Path, nargs="+", help="BVH files and folders")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument("--stage", choices=("analyze", "solve", "build"), default="analyze",
                   help="how far each clip goes (default analyze)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes of the local Dask cluster (default 2; 1 runs serially without Dask)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--labels", type=Path, metavar="CSV", help="clip id and description per row (e.g. the CMU index)")
    p.add_argument("--json", action="store_true", help="print survey.json")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_survey)


def _cmd_survey(args: argparse.Namespace) -> int:
    from cadgen.outdir import check_path_text, check_target
    from cadgen.survey import SurveySettings, run_survey

    check_path_text(args.out, "--out")
    check_target(args.out)
    res = run_survey(args.paths, args.out, SurveySettings(stage=args.stage), args.workers, args.scheduler,
                     args.labels, _progress(args))
    if args.json:
        print((Path(args.out) / "survey.json").read_text(), end="")
        return EXIT_OK
    print(f"surveyed {len(res.rows)} clips in {res.time_s:.1f} s on {res.engine} ({res.computed} computed, "
          f"{len(res.rows) - res.computed} from the cache) -> {args.out}/")
    print("  outcome   " + ", ".join(f"{k} {v}" for k, v in res.outcome.items()))
    best = [r for r in res.rows if r.get("mp") is not None]
    best.sort(key=lambda r: -r["mp"])
    for r in best[:5]:
        print(f"  {r['clip']:<20} Mp {r['mp']:6.1f}  {r.get('label') or ''}")
    if res.classes:
        c = res.classes
        print(f"  Mp >= {c['threshold']:.1f} picks the good motion types with precision {c['precision']:.2f}, "
              f"recall {c['recall']:.2f} ({c['good']} good, {c['other']} other labelled clips)")
    print("  survey.html (sortable, with pictures), survey.csv, survey.json")
    return EXIT_OK


COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (_add_analyze, _add_solve, _add_build, _add_check,
                                                                      _add_survey)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    from cadgen import __version__

    parser = _Parser(
        prog="cadgen",
        description=(
            "cadgen turns a motion-capture clip (BVH) into a mechanical automaton driven by one hand crank. "
            "Commands: 'analyze' (limbs, planes, bone angles, motion cycle, planarity), 'solve' (oscillation "
            "modules fitted to every limb, layout, mechanism.json), 'build' (STEP, laser DXF, bill of parts, "
            "report) and 'check' (collisions over a crank turn)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"cadgen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI.

    Args:
        argv: Arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    previous = _on_sigterm()
    try:
        return int(args.func(args))
    except CadgenError as exc:
        print(f"cadgen: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (KeyboardInterrupt, _Terminated) as exc:
        print("cadgen: interrupted" if isinstance(exc, KeyboardInterrupt) else "cadgen: terminated",
              file=sys.stderr)
        return 130 if isinstance(exc, KeyboardInterrupt) else 143
    except MemoryError:
        print("cadgen: error: out of memory (the input is too large for this machine)", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:  # noqa: BLE001 - a bug: one line (the traceback with CADGEN_DEBUG=1), exit 3
        if os.environ.get("CADGEN_DEBUG"):
            raise
        text = " ".join(str(exc).split())[:300]
        print(f"cadgen: internal error (a bug in cadgen, please report it with the input): "
              f"{type(exc).__name__}: {text} (CADGEN_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_BUG
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM, turned into an exception so the staging folder and worker processes are cleaned up."""


def _on_sigterm():  # noqa: ANN202 - the previous handler
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(_sig, _frame):  # noqa: ANN001, ANN202
        raise _Terminated()

    return signal.signal(signal.SIGTERM, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
