"""The generalisation set: variants of the shipped clips, each solved and checked, and a table of outcomes.

    python benchmarks/bench_generalisation.py [CLIP ...] [--samples N]

CLIP is a shipped clip's name (``examples/clips/NAME.bvh``) or a path to any BVH file (e.g. the held-out
``benchmarks/heldout/35_17_30fps.bvh``, which no test or example uses).

Per clip: played 0.6x and 1.6x as fast; the thigh and upper arm at 0.5x and 1.5x amplitude; each of the
eight limb joints frozen in turn; a still second first; a walk-in and walk-out (0.4 s fades); the skeleton at
0.5x and 2x size; half (or twice) the frame rate; the left hip's swing plane turned 20 deg and the left
shoulder's 40 deg about the vertical; both arms raised sideways (transverse) and the other way (across the
chest). Each case is
solved (``cadgen.solve``), framed as ``cadgen build`` frames it, and turned through ``--samples`` crank angles by the
assembly check (``cadgen.check``).
Outcomes: ``clean`` (the check passes: no overlap, every fit, joint and axle stack real), ``refused`` (a
one-line CadgenError: the reason is printed), ``fails`` (the check fails: what, is printed) or ``crashed`` (a
traceback: a bug). Prints one row per case and the totals.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))


def clip_path(name: str) -> Path:
    """A shipped clip's name (``examples/clips/NAME.bvh``) or a path to any BVH file."""
    p = Path(name)
    return p.resolve() if p.suffix == ".bvh" else ROOT / "examples" / "clips" / f"{name}.bvh"


def clip_cases(name: str, folder: Path, variants: bool) -> tuple[Path, list[tuple[str, Path]]]:
    """A clip's path and its cases to measure, ``(label, bvh)``: the clip as shipped and, with ``variants``, each
    generated variant of it written into ``folder``."""
    from variants import write_variant

    clip = clip_path(name)
    out = [("clip as shipped", clip)]
    if variants:
        out += [(v.name, write_variant(clip, v, folder).with_suffix(".bvh")) for v in cases(clip)]
    return clip, out


def cases(clip: Path) -> list:  # noqa: ANN001
    from variants import amplitude, frozen, idle_start, raised, resampled, scaled, speed, tilted, walk_in_out

    from solver.analysis import analyze
    from solver.bvh import read_bvh

    a = analyze(read_bvh(clip))
    joints = {c.name: c.joints for c in a.chains}  # (root joint, middle joint, end) per limb
    out = [speed(0.6), speed(1.6)]
    for limb in ("left_leg", "left_arm"):
        out += [amplitude(joints[limb][0], 0.5), amplitude(joints[limb][0], 1.5)]
    for limb in ("left_leg", "right_leg", "left_arm", "right_arm"):
        out += [frozen(joints[limb][0]), frozen(joints[limb][1])]
    fps = 1.0 / read_bvh(clip).frame_time
    out += [idle_start(1.0), walk_in_out(0.4), scaled(0.5), scaled(2.0), resampled(fps / 2 if fps > 50 else fps * 2)]
    out += [tilted(joints["left_leg"][0], 20.0), tilted(joints["left_arm"][0], 40.0)]
    # Both arms raised sideways (their swing round the vertical: transverse), and the other way (across the chest).
    arms = (joints["left_arm"][0], joints["right_arm"][0])
    return out + [raised(*arms, 90.0), raised(*arms, -90.0)]


def main(argv: list[str] | None = None) -> int:
    from variants import write_variant

    from cadgen.api import check, solve
    from cadgen.design import load_design
    from cadgen_base.errors import CadgenError

    ap = argparse.ArgumentParser()
    ap.add_argument("clips", nargs="*", default=["07_01", "002_01", "09_01", "23_15"],
                    help="shipped clip names (examples/clips) or paths to BVH files")
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--only", default="", help="run only the variants whose name contains this text")
    ap.add_argument("--sequential", action="store_true",
                    help="with fit.codesign off (no joint optimisation; the default is auto)")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, CPython {platform.python_version()}")
    print(f"{'clip':<11} {'variant':<28} {'outcome':<9} {'RMS med/worst':>13} {'clear mm':>8} {'s':>5}  reason")
    totals: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.clips:
            clip = clip_path(name)
            name = clip.stem
            for v in (v for v in cases(clip) if args.only in v.name):
                t0 = time.perf_counter()
                rms = clear = ""
                reason = ""
                try:
                    design = write_variant(clip, v, Path(tmp) / name, {"codesign": "off"} if args.sequential else None)
                    sol = solve(load_design(design))
                    # The machine as built: frame, stand and brackets planned, then turned.
                    rep = check(sol, samples=args.samples, out=Path(tmp) / "checks" / str(sum(totals.values()))).report
                    vals = sorted(x for bones in sol.final.values() for x in bones.values())
                    rms = f"{statistics.median(vals):.2f}/{vals[-1]:.2f}"
                    clear = f"{rep.min_clearance_mm:.2f}"
                    outcome = "clean" if rep.ok else "fails"
                    if not rep.ok:
                        what = [f"{c.a} x {c.b}" for c in rep.collisions[:2]] + \
                            [f"{d['a']} / {d['b']} {d['min_gap_mm']:.2f} mm" for d in rep.too_close[:2]] + \
                            [f"{u['axle']} not held" for u in rep.unheld[:2]] + \
                            [f"{u['a']} in {u['b']} unsupported" for u in rep.unsupported[:2]] + \
                            [f"{u['belt']} {u['why']}" for u in rep.belts[:2]] + \
                            [f"{u['axle']} in {u['span_mm']:g} mm" for u in rep.tilting[:2]] + \
                            [f"{pid} loose" for pid in rep.loose[:2]] + \
                            [f"{pid} hung on one axis" for pid in rep.wobbly[:2]]
                        reason = f"{rep.state}: " + ", ".join(what)
                except CadgenError as exc:
                    outcome, reason = "refused", str(exc).replace(tmp, "")
                except Exception:  # noqa: BLE001 - a bug: counted and shown
                    outcome, reason = "crashed", traceback.format_exc().strip().splitlines()[-1]
                totals[outcome] = totals.get(outcome, 0) + 1
                print(f"{name:<11} {v.name:<28} {outcome:<9} {rms:>13} {clear:>8} {time.perf_counter() - t0:5.0f}  "
                      f"{reason[:110]}", flush=True)
    n = sum(totals.values())
    print(f"\n{n} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(totals.items())))
    return 0 if totals.get("crashed", 0) == 0 and totals.get("fails", 0) == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
