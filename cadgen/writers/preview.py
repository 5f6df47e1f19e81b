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
                  frames: int = 36, fps: int = 12, dpi: int = 80) -> Path:
    """Write ``preview.gif``: one panel per limb, mocap (grey) and mechanism (colour).

    Matplotlib draws what does not move (panels, names, legend) once; each frame's limbs and title are then
    drawn on a copy of that picture with Pillow, in the panels' own pixel coordinates (fifteen times faster
    than redrawing the figure per frame, same picture).
    """
    from matplotlib import font_manager
    from matplotlib.lines import Line2D
    from PIL import Image, ImageDraw, ImageFont

    data = preview_frames(mech, targets, frames)
    names = [lb.name for lb in mech.limbs]
    fig, axes = plt.subplots(1, len(names), figsize=(2.5 * len(names), 2.9))
    axes = np.atleast_1d(axes)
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
    styles = (("mocap", (153, 153, 153), 4.0, 4.0), ("mech", (214, 39, 40), 2.0, 3.0))  # colour, lw, ms (points)
    axes[0].legend(handles=[Line2D([], [], color="0.6", lw=4, marker="o", ms=4, label="mocap"),
                            Line2D([], [], color="tab:red", lw=2, marker="o", ms=3, label="automaton")],
                   fontsize=7, loc="upper left")
    fig.suptitle(" ")
    fig.tight_layout(rect=(0, 0, 1, 0.9))  # room for the title above the panels' names
    # Drawn at twice the resolution and halved at the end: Pillow's lines are not antialiased.
    fig.set_dpi(2 * dpi)
    fig.canvas.draw()
    background = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    height = background.height
    # Every frame's points in pixels (rows down), while the figure still has its drawing resolution.
    pix = {}
    for ax, name in zip(axes, names):
        for key, *_ in styles:
            pts = data[name][key].reshape(-1, 2)
            xy = ax.transData.transform(np.column_stack([pts[:, 1], -pts[:, 0]]))
            xy[:, 1] = height - xy[:, 1]
            pix[name, key] = xy.reshape(data[name][key].shape)
    clips = []
    for ax in axes:
        (x0, y0), (x1, y1) = ax.bbox.get_points()
        clips.append((int(x0), int(height - y1), int(x1), int(height - y0)))
    px = 2 * dpi / 72  # pixels per point
    font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size=round(12 * px))
    plt.close(fig)

    images = []
    for k in range(frames):
        im = background.copy()
        for clip, name in zip(clips, names):
            # Drawn on the panel's own crop, so each limb stays inside its panel as the axes clip it.
            panel = im.crop(clip)
            draw = ImageDraw.Draw(panel)
            for key, colour, lw, ms in styles:
                line = [(float(x) - clip[0], float(y) - clip[1]) for x, y in pix[name, key][k]]
                draw.line(line, fill=colour, width=max(1, round(lw * px)), joint="curve")
                r = ms * px / 2
                for x, y in line:
                    draw.ellipse((x - r, y - r, x + r, y + r), fill=colour)
            im.paste(panel, clip[:2])
        title = f"{mech.name}: crank angle {360 * k / frames:5.1f} deg"
        ImageDraw.Draw(im).text((im.width / 2, 0.03 * height), title, fill=(0, 0, 0), font=font, anchor="mt")
        images.append(im.reduce(2))
    # One palette for all frames (from the first): a few colours, no dithering, and fast.
    palette = images[0].quantize(colors=64, dither=Image.Dither.NONE)
    gif = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path.parent.mkdir(parents=True, exist_ok=True)
    gif[0].save(path, save_all=True, append_images=gif[1:], duration=round(1000 / fps), loop=0)
    return path
