"""New motions made from the shipped clips, written back as BVH text: the generalisation set.

Each variant keeps the clip's skeleton (HIERARCHY copied verbatim) and edits its
motion table: speed (frame time), per-joint amplitude about the clip's mean pose,
a frozen joint, an idle stretch before the motion, a walk-in and walk-out (the
motion faded in from, and out to, a still pose). Euler angles are blended
linearly, which is close enough for these small deviations about a pose.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from solver.bvh import Clip, read_bvh


@dataclass(frozen=True)
class Variant:
    """A named edit of a clip."""

    name: str
    edit: Callable[[Clip], tuple[np.ndarray, float]]  # -> (motion rows, frame time)


def _rot_columns(clip: Clip, joint: str | None = None) -> np.ndarray:
    cols = []
    for j in clip.joints:
        if joint is not None and j.name != joint:
            continue
        for k, ch in enumerate(j.channels):
            if ch.endswith("rotation"):
                cols.append(j.first_channel + k)
    return np.asarray(cols, dtype=int)


def _first(clip: Clip) -> int:
    """First motion frame (CMU's Hahne files open with a reference pose in frame 0)."""
    return 1 if clip.n_frames > 2 else 0


def speed(factor: float) -> Variant:
    """Played ``factor`` times as fast."""
    return Variant(f"speed {factor:g}x", lambda c: (c.motion.copy(), c.frame_time / factor))


def amplitude(joint: str, factor: float) -> Variant:
    """One joint's rotations scaled about their mean."""
    def edit(c: Clip) -> tuple[np.ndarray, float]:
        m = c.motion.copy()
        cols = _rot_columns(c, joint)
        f = _first(c)
        mean = m[f:, cols].mean(axis=0)
        m[f:, cols] = mean + factor * (m[f:, cols] - mean)
        return m, c.frame_time
    return Variant(f"{joint} amplitude {factor:g}x", edit)


def frozen(joint: str) -> Variant:
    """One joint held at its mean rotation."""
    def edit(c: Clip) -> tuple[np.ndarray, float]:
        m = c.motion.copy()
        cols = _rot_columns(c, joint)
        f = _first(c)
        m[f:, cols] = m[f:, cols].mean(axis=0)
        return m, c.frame_time
    return Variant(f"{joint} frozen", edit)


def idle_start(seconds: float) -> Variant:
    """The first motion pose held still for ``seconds`` before the motion."""
    def edit(c: Clip) -> tuple[np.ndarray, float]:
        f = _first(c)
        k = int(round(seconds / c.frame_time))
        still = np.repeat(c.motion[f:f + 1], k, axis=0)
        return np.concatenate([c.motion[:f], still, c.motion[f:]]), c.frame_time
    return Variant(f"idle {seconds:g} s first", edit)


def walk_in_out(fade_s: float, still_s: float = 0.5) -> Variant:
    """Standing still, the motion fading in over ``fade_s``, the clip, fading out, standing still again."""
    def edit(c: Clip) -> tuple[np.ndarray, float]:
        f = _first(c)
        m = c.motion[f:].copy()
        cols = _rot_columns(c)
        pose = m[:, cols].mean(axis=0)
        n = m.shape[0]
        k = min(int(round(fade_s / c.frame_time)), n // 3)
        alpha = np.ones(n)
        alpha[:k] = np.linspace(0.0, 1.0, k)
        alpha[n - k:] = np.linspace(1.0, 0.0, k)
        m[:, cols] = pose + alpha[:, None] * (m[:, cols] - pose)
        s = int(round(still_s / c.frame_time))
        head = np.repeat(m[:1], s, axis=0)
        tail = np.repeat(m[-1:], s, axis=0)
        return np.concatenate([c.motion[:f], head, m, tail]), c.frame_time
    return Variant(f"walk-in/out {fade_s:g} s", edit)


def bvh_text(source: Path, variant: Variant) -> str:
    """The variant of the clip at ``source`` as BVH text."""
    clip = read_bvh(source)
    motion, frame_time = variant.edit(clip)
    text = source.read_text()
    head = text[: text.index("MOTION")]
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in motion)
    return f"{head}MOTION\nFrames: {motion.shape[0]}\nFrame Time: {frame_time:.7f}\n{rows}\n"


def write_variant(source: Path, variant: Variant, folder: Path) -> Path:
    """Write the variant's BVH and a design.json naming it into ``folder``; return the design's path."""
    import json
    import re

    folder.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_]+", "_", f"{source.stem}_{variant.name}").strip("_")
    (folder / f"{stem}.bvh").write_text(bvh_text(source, variant))
    design = folder / f"{stem}.json"
    design.write_text(json.dumps({"name": stem, "motion": {"bvh": f"{stem}.bvh"}}))
    return design
