"""The ``cadgen`` command line: parse, call, report, exit code.

Exit codes: 0 success, 1 the work ran but its result fails a check (used by
later commands such as ``check``), 2 bad input or usage (one line on stderr,
never a traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from solver.errors import CadgenError

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        return int(a), int(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:END frame numbers, got {text!r}") from None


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

    clip = read_bvh(args.clip)
    threshold = DEFAULT_FIXED_THRESHOLD_RAD if args.fixed_threshold is None else args.fixed_threshold
    if not (math.isfinite(threshold) and threshold >= 0):
        raise CadgenError(f"--fixed-threshold must be a non-negative number, got {threshold}")
    result = analyze(clip, AnalysisOptions(frames=args.frames, fixed_threshold_rad=threshold, source="--frames"))
    plot_path = None
    if args.plot is not None:
        from cadgen.plots import plot_bone_angles

        plot_path = plot_bone_angles(result, args.plot)
    if args.json:
        doc = result.to_dict()
        if plot_path is not None:
            doc["plot"] = str(plot_path)
        print(json.dumps(doc, indent=2, allow_nan=False, default=_json_default))
    else:
        print(format_analysis(result))
        if plot_path is not None:
            print(f"\nplot written to {plot_path}")
    return EXIT_OK


def _json_default(o: object) -> object:
    if isinstance(o, float) and not math.isfinite(o):
        return None
    raise TypeError(type(o).__name__)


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


Command = tuple[str, Callable[[argparse._SubParsersAction], None]]
COMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (_add_analyze,)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    from cadgen import __version__

    parser = argparse.ArgumentParser(
        prog="cadgen",
        description=(
            "cadgen turns a motion-capture clip (BVH) into a mechanical automaton driven by one hand crank. "
            "Available now: 'analyze' (limbs, planes, bone angles, motion cycle, planarity). "
            "Motion fitting ('solve'), CAD output ('build') and the collision check ('check') are being built."
        ),
    )
    parser.add_argument("--version", action="version", version=f"cadgen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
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
    try:
        return int(args.func(args))
    except CadgenError as exc:
        print(f"cadgen: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("cadgen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
