"""New motions made from the shipped clips, written back as BVH text: the generalisation set.

Each variant keeps the clip's skeleton (HIERARCHY copied verbatim) and edits its
motion table: speed (frame time), per-joint amplitude about the clip's mean pose,
a frozen joint, an idle stretch before the motion, a walk-in and walk-out (the
motion faded in from, and out to, a still pose), a skeleton of another size (its
offsets scaled), another frame rate (resampled), a limb's swing plane
tilted (its root joint turned about the vertical at every frame), and both arms
raised sideways into the transverse plane. Euler angles are blended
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
    header: Callable[[str], str] | None = None  # edits the HIERARCHY text (the skeleton's offsets)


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


def scaled(factor: float) -> Variant:
    """A skeleton ``factor`` times the size (every OFFSET and the root's translation), moving the same way."""
    import re

    def edit(c: Clip) -> tuple[np.ndarray, float]:
        m = c.motion.copy()
        root = c.joints[0]
        for k, ch in enumerate(root.channels):
            if ch.endswith("position"):
                m[:, root.first_channel + k] *= factor
        return m, c.frame_time

    def header(text: str) -> str:
        return re.sub(r"(OFFSET)((?:\s+[-+0-9.eE]+){3})",
                      lambda mt: mt.group(1) + "".join(f" {float(v) * factor:.6f}" for v in mt.group(2).split()), text)
    return Variant(f"skeleton {factor:g}x", edit, header)


def resampled(fps: float) -> Variant:
    """The same motion sampled at ``fps`` frames per second (linear in time, angles unwrapped first)."""
    def edit(c: Clip) -> tuple[np.ndarray, float]:
        f = _first(c)
        m = c.motion[f:]
        t = np.arange(m.shape[0]) * c.frame_time
        dt = 1.0 / fps
        tn = np.arange(0.0, t[-1] + 1e-9, dt)
        cols = _rot_columns(c)
        src = m.copy()
        src[:, cols] = np.degrees(np.unwrap(np.radians(src[:, cols]), axis=0))
        out = np.stack([np.interp(tn, t, src[:, j]) for j in range(src.shape[1])], axis=1)
        out[:, cols] = (out[:, cols] + 180.0) % 360.0 - 180.0
        return np.concatenate([c.motion[:f], out]), dt
    return Variant(f"{fps:.0f} fps", edit)


def tilted(joint: str, degrees: float, axis: str = "y") -> Variant:
    """One joint's rotation turned by ``degrees`` about its parent's ``axis`` (default the vertical, y) at every
    frame, so the limb below it swings in a plane tilted by that much (towards another body plane). About the
    forward axis (z) by about 90 deg an arm is raised sideways and its swing lies in the transverse plane."""
    from scipy.spatial.transform import Rotation

    def edit(c: Clip) -> tuple[np.ndarray, float]:
        m = c.motion.copy()
        j = next(jt for jt in c.joints if jt.name == joint)
        rot = [(k, ch[0].upper()) for k, ch in enumerate(j.channels) if ch.endswith("rotation")]
        cols = [j.first_channel + k for k, _ in rot]
        seq = "".join(axis for _, axis in rot)  # BVH: intrinsic, in channel order
        r = Rotation.from_euler(axis, degrees, degrees=True) * Rotation.from_euler(seq, m[:, cols], degrees=True)
        m[:, cols] = r.as_euler(seq, degrees=True)
        return m, c.frame_time
    about = "" if axis == "y" else f" about {axis}"
    return Variant(f"{joint} tilted {degrees:g} deg{about}", edit)


def raised(left: str, right: str, degrees: float = 90.0) -> Variant:
    """Both arms raised sideways by ``degrees`` about their parents' forward (z) axis at every frame (the left
    arm's joint ``left`` by +degrees, the right's ``right`` by -degrees): at 90 deg they swing round the
    vertical, in the transverse plane, like a walker holding its arms out."""
    up, down = tilted(left, degrees, "z"), tilted(right, -degrees, "z")

    def edit(c: Clip) -> tuple[np.ndarray, float]:
        import dataclasses

        m, ft = up.edit(c)
        return down.edit(dataclasses.replace(c, motion=m))[0], ft
    return Variant(f"arms raised {degrees:g} deg", edit)


def bvh_text(source: Path, variant: Variant) -> str:
    """The variant of the clip at ``source`` as BVH text."""
    clip = read_bvh(source)
    motion, frame_time = variant.edit(clip)
    text = source.read_text()
    head = text[: text.index("MOTION")]
    if variant.header is not None:
        head = variant.header(head)
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in motion)
    return f"{head}MOTION\nFrames: {motion.shape[0]}\nFrame Time: {frame_time:.7f}\n{rows}\n"


def write_variant(source: Path, variant: Variant, folder: Path, fit: dict | None = None) -> Path:
    """Write the variant's BVH and a design.json naming it into ``folder``; return the design's path. ``fit``:
    the design's fit settings (e.g. ``{"codesign": "auto"}``), none by default."""
    import json
    import re

    folder.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", f"{source.stem}_{variant.name}").strip("_")
    (folder / f"{stem}.bvh").write_text(bvh_text(source, variant))
    design = folder / f"{stem}.json"
    design.write_text(json.dumps({"name": stem, "motion": {"bvh": f"{stem}.bvh"}, **({"fit": fit} if fit else {})}))
    return design
