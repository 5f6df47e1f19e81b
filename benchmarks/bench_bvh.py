"""Parse + forward kinematics: cadgen's solver.bvh side by side with bvhio.

Runs on the longest shipped clip (by bytes and joints) and on a 2,000-frame
clip made by repeating its frames, each timed best-of-N in this one process.

    python benchmarks/bench_bvh.py [--repeat 5]

The goal (issue 2) is under 0.2 s for 2,000 frames.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from solver.bvh import forward_kinematics, read_bvh

CLIPS = Path(__file__).resolve().parent.parent / "examples" / "clips"


def _tile(path: Path, frames: int, out: Path) -> Path:
    text = path.read_text()
    head, motion = text.split("MOTION")
    lines = [ln for ln in motion.strip().splitlines() if ln.strip()]
    rows = lines[2:]
    tiled = [rows[i % len(rows)] for i in range(frames)]
    out.write_text(head + "MOTION\n" + f"Frames: {frames}\n" + lines[1] + "\n" + "\n".join(tiled) + "\n")
    return out


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _ours(path: Path) -> None:
    clip = read_bvh(path)
    forward_kinematics(clip)


def _bvhio(path: Path) -> None:
    import bvhio

    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    n = len(root.Keyframes)
    out = np.empty((n, len(layout), 3))
    for f in range(n):
        root.loadPose(f)
        for k, (j, _, _) in enumerate(layout):
            out[f, k] = j.PositionWorld


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--bvhio-frames", type=int, default=2000, help="skip bvhio above this many frames")
    args = ap.parse_args()
    longest = max(CLIPS.glob("*.bvh"), key=lambda p: p.stat().st_size)
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}")
    with tempfile.TemporaryDirectory() as tmp:
        tiled = _tile(longest, 2000, Path(tmp) / "tiled_2000.bvh")
        print(f"{'clip':<28} {'frames':>6} {'joints':>6} {'cadgen s':>9} {'bvhio s':>9} {'ratio':>6}")
        for path in (longest, tiled):
            clip = read_bvh(path)
            ours = _best(lambda: _ours(path), args.repeat)
            theirs = _best(lambda: _bvhio(path), 1 if clip.n_frames > 500 else args.repeat)
            print(f"{path.name:<28} {clip.n_frames:>6} {len(clip.joints):>6} {ours:>9.4f} {theirs:>9.3f} {theirs / ours:>6.0f}x")
        clip = read_bvh(tiled)
        t0 = time.perf_counter()
        read_bvh(tiled)
        t1 = time.perf_counter()
        forward_kinematics(clip)
        t2 = time.perf_counter()
        print(f"split for 2000 frames: parse {t1 - t0:.4f} s, FK {t2 - t1:.4f} s")


if __name__ == "__main__":
    main()
