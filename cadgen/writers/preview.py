"""Animated preview: the mocap limbs against the simulated automaton's links, over one crank turn.

Per limb, in its plane: the mocap bones (grey, from the analysed bone
angles) and the mechanism's links (coloured, from the kinematic model of
the mechanism document), both drawn from the limb's joint with the
mechanism's link lengths, at the same phase. One GIF frame per sampled
crank angle, the angle in the title.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

from solver.kinematics import simulate  # noqa: E402
from solver.mechanism import Mechanism  # noqa: E402


def preview_frames(mech: Mechanism, targets: dict[str, tuple[np.ndarray, np.ndarray]], frames: int
                   ) -> dict[str, dict[str, np.ndarray]]:
    """Per limb, the in-plane points of mocap and mechanism at ``frames`` phases of one cycle.

    Args:
        mech: The mechanism.
        targets: Per limb, the two mocap bone angles (relative) over one cycle (``n + 1`` samples).
        frames: Frames of the animation.

    Returns:
        ``{limb: {"mocap": (frames, 3, 2), "mech": (frames, 3, 2)}}`` joint, middle joint, end.
    """
    crank = 2 * np.pi * np.arange(frames) / frames
    poses = simulate(mech, crank)
    out = {}
    for limb in mech.limbs:
        name = limb.name
        l1, l2 = float(limb.links["l1"]), float(limb.links["l2"])
        a1 = poses.link_angle[f"{name}/l1"]
        a2 = poses.link_angle[f"{name}/l2"]
        t1, t2 = targets[name]
        n = t1.size - 1
        phase = np.arange(frames) * n / frames
        m1 = np.interp(phase, np.arange(n + 1), t1)
        m2 = m1 + np.interp(phase, np.arange(n + 1), t2)

        def chain(b1: np.ndarray, b2: np.ndarray) -> np.ndarray:
            p0 = np.zeros((frames, 2))
            p1 = p0 + l1 * np.stack([np.cos(b1), np.sin(b1)], axis=1)
            p2 = p1 + l2 * np.stack([np.cos(b2), np.sin(b2)], axis=1)
            return np.stack([p0, p1, p2], axis=1)

        out[name] = {"mocap": chain(m1, m2), "mech": chain(a1, a2)}
    return out


def write_preview(mech: Mechanism, targets: dict[str, tuple[np.ndarray, np.ndarray]], path: Path,
                  frames: int = 36, fps: int = 12) -> Path:
    """Write ``preview.gif``: one panel per limb, mocap (grey) and mechanism (colour)."""
    data = preview_frames(mech, targets, frames)
    names = [lb.name for lb in mech.limbs]
    fig, axes = plt.subplots(1, len(names), figsize=(2.5 * len(names), 2.9))
    axes = np.atleast_1d(axes)
    artists = []
    for ax, name in zip(axes, names):
        d = data[name]
        # Plane axes: e1 points down (sagittal/coronal), so plot (e2, -e1): up is up.
        allp = np.concatenate([d["mocap"], d["mech"]]).reshape(-1, 2)
        u, v = allp[:, 1], -allp[:, 0]
        # A square window round everything the limb sweeps (arms may go overhead), joint included.
        half = 0.55 * max(np.ptp(u), np.ptp(v), 1e-9)
        cu, cv = (u.max() + u.min()) / 2, (v.max() + v.min()) / 2
        ax.set_xlim(cu - half, cu + half)
        ax.set_ylim(cv - half, cv + half)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        (mo,) = ax.plot([], [], "-o", color="0.6", lw=4, ms=4, label="mocap")
        (me,) = ax.plot([], [], "-o", color="tab:red", lw=2, ms=3, label="automaton")
        artists.append((mo, me, d))
    axes[0].legend(fontsize=7, loc="upper left")
    title = fig.suptitle("")

    def draw(k: int):  # noqa: ANN202
        out = []
        for mo, me, d in artists:
            for line, key in ((mo, "mocap"), (me, "mech")):
                pts = d[key][k]
                line.set_data(pts[:, 1], -pts[:, 0])
                out.append(line)
        title.set_text(f"{mech.name}: crank angle {360 * k / frames:5.1f} deg")
        return out

    fig.tight_layout(rect=(0, 0, 1, 0.9))  # room for the title above the panels' names
    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return path
