"""How ``cadgen analyze`` scales: a long clip and a huge hierarchy (issue 17's figures).

* frames: the CMU walk 07_01 (31 joints, 62 channels, 120 fps) with its motion table
  tiled to N frames (the walk repeats, so there is a cycle to find);
* joints: the same walk with N extra joints (chains of 8 under the head, like a
  rig's hair or cloth bones), so the limb search has N + 38 joints to go through.

Each run is a fresh ``cadgen analyze --json`` process, timed on the wall clock,
with its peak memory (ru_maxrss of the child). Goals: 100,000 frames in <= 10 s
and <= 600 MB; 8,000 extra joints in <= 2 s.

    python benchmarks/bench_scale.py [--frames 12500 25000 50000 100000] [--joints 2000 4000 8000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CLIP = ROOT / "examples" / "clips" / "07_01.bvh"


def long_clip(frames: int) -> str:
    """07_01 with its frames (after the reference frame 0) tiled to ``frames``."""
    text = CLIP.read_text()
    head, motion = text.split("MOTION", 1)
    lines = [ln for ln in motion.strip().splitlines()]
    rows = lines[2:]
    body = rows[1:]
    out = [rows[0]] + [body[k % len(body)] for k in range(frames - 1)]
    return head + f"MOTION\nFrames: {frames}\nFrame Time: 0.008333\n" + "\n".join(out) + "\n"


def many_joints(extra: int, chain: int = 8) -> str:
    """07_01 with ``extra`` joints added under the head, in chains of ``chain`` (no channels: static)."""
    text = CLIP.read_text()
    at = text.index("JOINT Head")
    brace = text.index("{", at)
    endsite = text.index("End Site", brace)
    block = []
    made = 0
    while made < extra:
        n = min(chain, extra - made)
        for k in range(n):
            block.append(f"JOINT x{made + k}\n{{\nOFFSET 0 0.1 0.01\n")
        block.append("End Site\n{\nOFFSET 0 0.1 0\n}\n" + "}\n" * n)
        made += n
    return text[:endsite] + "".join(block) + text[endsite:]


_WRAP = ("import resource, subprocess, sys; "
         "rc = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE).returncode; "
         "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def run(path: Path) -> tuple[float, float, int]:
    """Wall seconds, peak MB and exit code of ``cadgen analyze --json path`` in a fresh process.

    A small wrapper process starts it, so ru_maxrss of its children is this run's alone.
    """
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _WRAP, sys.executable, "-m", "cadgen", "analyze", str(path),
                           "--json"], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    rc, kb = proc.stdout.split()
    return wall, int(kb) / 1024.0, int(rc)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, nargs="*", default=[12_500, 25_000, 50_000, 100_000])
    ap.add_argument("--joints", type=int, nargs="*", default=[2_000, 4_000, 8_000])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for n in sorted(args.frames):
            p = Path(tmp) / f"frames_{n}.bvh"
            p.write_text(long_clip(n))
            wall, mb, rc = run(p)
            print(f"frames {n:>7,}: {wall:6.2f} s wall, peak {mb:6.0f} MB, exit {rc}  ({os.path.getsize(p) / 2**20:.0f} MB file)")
        for n in sorted(args.joints):
            p = Path(tmp) / f"joints_{n}.bvh"
            p.write_text(many_joints(n))
            wall, mb, rc = run(p)
            print(f"joints {n + 38:>7,}: {wall:6.2f} s wall, peak {mb:6.0f} MB, exit {rc}")


if __name__ == "__main__":
    main()
