"""BVH reading and vectorised forward kinematics.

The reader accepts any channel order and count per joint, End Sites, tabs,
CRLF line ends, any frame time and any joint names. Every problem in the file
raises :class:`~cadgen_base.errors.BVHError` naming the file and the line.

Conventions (those of the Biovision format and of every common exporter):

* A joint's local transform is ``T(t) @ R`` where ``t`` is its offset with
  each component that has a position channel replaced by that channel and ``R`` is the product of its
  rotation channels *in the order they are listed* (so ``Zrotation Yrotation
  Xrotation`` gives ``R = Rz @ Ry @ Rx``), angles in degrees.
* End Sites become joints of their own (no channels) named
  ``<parent>/EndSite``, so that the tip of the last bone has a position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from cadgen_base.errors import BVHError
from cadgen_base.files import read_input

MAX_BVH_BYTES = 512 << 20  # a 100,000-frame clip of a 31-joint skeleton is about 60 MB
MAX_ABS_VALUE = 1e7  # offsets and channel values: no skeleton or angle is larger; beyond, float maths degrades
MIN_FRAME_TIME_S, MAX_FRAME_TIME_S = 1e-5, 10.0
MAX_JOINTS = 100_000


def _q(tok: str, n: int = 20) -> str:
    """A short quoted excerpt of a token for an error message."""
    return repr(tok if len(tok) <= n else tok[:n] + "...")

CHANNEL_NAMES = (
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
)
_CHANNEL_LOOKUP = {c.lower(): c for c in CHANNEL_NAMES}


@dataclass(frozen=True)
class Joint:
    """A joint of the skeleton (or an End Site).

    Attributes:
        name: Joint name as in the file (End Sites: ``<parent>/EndSite``).
        parent: Index of the parent joint, -1 for the root.
        offset: Offset from the parent in the parent's frame, file units.
        channels: Channel names in file order (empty for End Sites).
        first_channel: Column of the first channel in the motion table.
        is_end_site: True for End Sites.
        line: Line of the joint's declaration in the file.
    """

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    first_channel: int
    is_end_site: bool
    line: int


@dataclass(frozen=True, eq=False)
class Clip:
    """A parsed BVH clip.

    Attributes:
        path: The file it came from (or ``<string>``).
        joints: Joints in file order; a parent always precedes its children.
        frame_time: Seconds per frame.
        motion: Channel values, shape ``(frames, channels)``, degrees and
            file units.
        motion_line: File line of frame 0 (frame ``k`` is on line
            ``motion_line + k`` when the file has no blank lines in between).
        frames_line: File line of the ``Frames:`` header.
    """

    path: str
    joints: tuple[Joint, ...]
    frame_time: float
    motion: np.ndarray
    motion_line: int
    frames_line: int = 0

    @property
    def n_frames(self) -> int:
        """Number of frames in the motion table."""
        return int(self.motion.shape[0])

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names, End Sites included, in file order."""
        return tuple(j.name for j in self.joints)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``.

        Raises:
            KeyError: If there is no such joint.
        """
        return self._index[name]

    def children(self, i: int) -> list[int]:
        """Indices of the direct children of joint ``i`` (a new list)."""
        return list(self._children[i])

    @cached_property
    def _index(self) -> dict[str, int]:
        return {j.name: i for i, j in enumerate(self.joints)}

    @cached_property
    def _children(self) -> tuple[tuple[int, ...], ...]:
        # Built once: looking children up joint by joint made the limb search quadratic in joints.
        kids: list[list[int]] = [[] for _ in self.joints]
        for k, j in enumerate(self.joints):
            if j.parent >= 0:
                kids[j.parent].append(k)
        return tuple(tuple(k) for k in kids)


@dataclass(frozen=True, eq=False)
class Pose:
    """World transforms of every joint at every frame.

    Attributes:
        positions: Shape ``(frames, joints, 3)``, file units.
        rotations: Shape ``(frames, joints, 3, 3)``; column ``k`` is the joint
            frame's local axis ``k`` in world coordinates.
        joint_rotations: The same per joint, each ``(frames, 3, 3)``.
    """

    positions: np.ndarray
    joint_rotations: tuple[np.ndarray, ...] = field(repr=False)

    @cached_property
    def rotations(self) -> np.ndarray:
        """Shape ``(frames, joints, 3, 3)``, stacked on first use (joints without rotation channels share
        their parent's array until then, which keeps huge rigs and long clips small)."""
        return np.stack(self.joint_rotations, axis=1)


def read_bvh(path: str | Path) -> Clip:
    """Read a BVH file.

    Args:
        path: The file.

    Returns:
        The parsed clip.

    Raises:
        BVHError: The file is missing, unreadable or malformed; the message
            names the file and line.
    """
    p = Path(path)
    raw = read_input(p, MAX_BVH_BYTES, "clip", BVHError)
    # Say nothing of the content of a file that is not BVH at all (it may be anything the user pointed at).
    if raw.lstrip()[:9].upper() != b"HIERARCHY":
        raise BVHError("not a BVH file (a BVH file starts with HIERARCHY)", file=p, line=1)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_bvh(text, str(p))


def parse_bvh(text: str, path: str = "<string>") -> Clip:
    """Parse BVH text.

    Args:
        text: The whole file's text.
        path: Name used in error messages.

    Returns:
        The parsed clip.

    Raises:
        BVHError: On any syntax or data problem, naming ``path`` and the line.
    """
    lines = text.splitlines()  # handles CRLF, CR and LF alike
    n_lines = len(lines)

    # Hierarchy: tokens with their line numbers, up to the MOTION line.
    tokens: list[tuple[str, int]] = []
    motion_at = None
    for ln, line in enumerate(lines, start=1):
        stripped = line.strip()
        if stripped.upper() == "MOTION":
            motion_at = ln
            break
        tokens.extend((tok, ln) for tok in stripped.replace("{", " { ").replace("}", " } ").split())
    if not tokens:
        raise BVHError("file is empty", file=path, line=1)
    if tokens[0][0].upper() != "HIERARCHY":
        raise BVHError(f"expected HIERARCHY, found {_q(tokens[0][0])}", file=path, line=tokens[0][1])

    joints: list[Joint] = []
    pos = 1
    n_channels = 0

    def expect_more(what: str) -> tuple[str, int]:
        if pos >= len(tokens):
            last = tokens[-1][1] if tokens else 1
            where = motion_at if motion_at is not None else max(n_lines, last)
            raise BVHError(f"file ends inside the hierarchy, expected {what}", file=path, line=where)
        return tokens[pos]

    def number(what: str) -> float:
        nonlocal pos
        tok, ln = expect_more(what)
        try:
            val = float(tok)
        except ValueError:
            raise BVHError(f"expected a number for {what}, found {_q(tok)}", file=path, line=ln) from None
        if not math.isfinite(val):
            raise BVHError(f"{what} is not finite ({_q(tok)})", file=path, line=ln)
        if abs(val) > MAX_ABS_VALUE:
            raise BVHError(f"{what} {_q(tok)} is out of range (at most {MAX_ABS_VALUE:g} in size)", file=path,
                           line=ln)
        pos += 1
        return val

    def keyword(word: str) -> int:
        nonlocal pos
        tok, ln = expect_more(word)
        if tok.upper() != word.upper():
            raise BVHError(f"expected {word}, found {_q(tok)}", file=path, line=ln)
        pos += 1
        return ln

    def open_joint(parent: int, end_site: bool, name: str, decl_line: int) -> int:
        """Read a joint's ``{``, OFFSET and CHANNELS and add it; returns its index."""
        nonlocal pos, n_channels
        if len(joints) >= MAX_JOINTS:
            raise BVHError(f"more than {MAX_JOINTS:,} joints", file=path, line=decl_line)
        keyword("{")
        keyword("OFFSET")
        offset = (number("OFFSET x"), number("OFFSET y"), number("OFFSET z"))
        channels: tuple[str, ...] = ()
        first = n_channels
        if not end_site:
            tok, ln = expect_more("CHANNELS")
            if tok.upper() == "CHANNELS":
                pos += 1
                tok, ln = expect_more("channel count")
                if not (tok.isdigit() and len(tok) <= 2):
                    raise BVHError(f"expected a channel count 0..6, found {_q(tok)}", file=path, line=ln)
                count = int(tok)
                if count > 6:
                    raise BVHError(f"channel count {count} is not 0..6", file=path, line=ln)
                pos += 1
                chans = []
                for _ in range(count):
                    ctok, cln = expect_more("a channel name")
                    canon = _CHANNEL_LOOKUP.get(ctok.lower())
                    if canon is None:
                        raise BVHError(
                            f"unknown channel {_q(ctok)} (expected one of {', '.join(CHANNEL_NAMES)})",
                            file=path,
                            line=cln,
                        )
                    if canon in chans:
                        raise BVHError(f"channel {canon} listed twice", file=path, line=cln)
                    chans.append(canon)
                    pos += 1
                channels = tuple(chans)
                n_channels += count
        joints.append(Joint(name, parent, offset, channels, first, end_site, decl_line))
        return len(joints) - 1

    tok, ln = expect_more("ROOT")
    if tok.upper() != "ROOT":
        raise BVHError(f"expected ROOT, found {_q(tok)}", file=path, line=ln)
    pos += 1
    name_tok, name_ln = expect_more("the root's name")
    pos += 1
    # An explicit stack, not recursion: a hierarchy may be nested as deep as it likes.
    stack = [(open_joint(-1, False, name_tok, name_ln), False, name_tok)]
    while stack:
        idx, end_site, name = stack[-1]
        tok, ln = expect_more("}")
        up = tok.upper()
        if up == "}":
            pos += 1
            stack.pop()
            continue
        if end_site:
            raise BVHError(f"unexpected {_q(tok)} inside End Site", file=path, line=ln)
        if up == "JOINT":
            pos += 1
            ntok, nln = expect_more("a joint name")
            pos += 1
            stack.append((open_joint(idx, False, ntok, nln), False, ntok))
        elif up == "END":
            pos += 1
            stok, sln = expect_more("Site")
            if stok.upper() != "SITE":
                raise BVHError(f"expected 'End Site', found 'End {_q(stok)}'", file=path, line=sln)
            pos += 1
            stack.append((open_joint(idx, True, f"{name}/EndSite", ln), True, f"{name}/EndSite"))
        else:
            raise BVHError(f"expected JOINT, End Site or }}, found {_q(tok)}", file=path, line=ln)
    if pos < len(tokens):
        tok, ln = tokens[pos]
        raise BVHError(f"unexpected {_q(tok)} after the hierarchy (a second ROOT is not supported)", file=path, line=ln)
    if motion_at is None:
        raise BVHError("no MOTION section", file=path, line=n_lines or 1)
    seen: set[str] = set()
    for j in joints:
        if j.name in seen:
            raise BVHError(f"joint name {_q(j.name, 40)} used twice", file=path, line=j.line)
        seen.add(j.name)

    # MOTION header.
    def header(idx: int, key: str) -> str:
        if idx >= n_lines:
            raise BVHError(f"file ends before the '{key}' line", file=path, line=n_lines)
        line = lines[idx].strip()
        if not line.lower().startswith(key.lower()):
            raise BVHError(f"expected '{key} ...', found {_q(line)}", file=path, line=idx + 1)
        return line[len(key):].strip()

    i = motion_at  # 0-based index of the line after MOTION
    while i < n_lines and not lines[i].strip():
        i += 1
    frames_line = i + 1
    frames_txt = header(i, "Frames:")
    try:
        if len(frames_txt) > 12:
            raise ValueError(frames_txt)
        n_frames = int(frames_txt)
    except ValueError:
        raise BVHError(f"frame count {_q(frames_txt)} is not a whole number", file=path, line=i + 1) from None
    if n_frames <= 0:
        raise BVHError(f"clip has {n_frames} frames", file=path, line=i + 1)
    i += 1
    ft_txt = header(i, "Frame Time:")
    try:
        frame_time = float(ft_txt)
    except ValueError:
        raise BVHError(f"frame time {_q(ft_txt)} is not a number", file=path, line=i + 1) from None
    if not (math.isfinite(frame_time) and MIN_FRAME_TIME_S <= frame_time <= MAX_FRAME_TIME_S):
        raise BVHError(f"frame time {_q(ft_txt)} must be a positive number of {MIN_FRAME_TIME_S:g} to {MAX_FRAME_TIME_S:g} seconds",
                       file=path, line=i + 1)
    i += 1

    # Frame lines: the count per line is checked first, the numbers all at once.
    first_line = i + 1
    rows: list[str] = []
    row_lines: list[int] = []
    for k in range(i, n_lines):
        line = lines[k]
        if not line.strip():
            continue
        if len(rows) == n_frames:
            raise BVHError(
                f"more frame lines than 'Frames: {n_frames}' announces", file=path, line=k + 1
            )
        rows.append(line)
        row_lines.append(k + 1)
    if len(rows) < n_frames:
        raise BVHError(
            f"file is truncated: 'Frames: {n_frames}' but only {len(rows)} frame lines",
            file=path,
            line=n_lines,
        )
    if n_channels == 0:
        motion = np.zeros((n_frames, 0))
    else:
        motion = _numbers(rows, row_lines, n_channels, path)
        bad = ~(np.abs(motion) <= MAX_ABS_VALUE)  # NaN and infinities too
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise BVHError(
                f"value {_q(rows[r].split()[c])} in channel {c + 1} is not finite or out of range "
                f"(at most {MAX_ABS_VALUE:g})", file=path, line=row_lines[r]
            )
    return Clip(path, tuple(joints), frame_time, motion, first_line, frames_line)


def _numbers(rows: list[str], row_lines: list[int], n_channels: int, path: str) -> np.ndarray:
    """The frame table as floats, shape ``(frames, n_channels)``.

    numpy's C reader does the work; only when it refuses the table is it read
    again line by line, to name the line with the wrong count or a bad token.
    """
    try:
        table = np.loadtxt(rows, dtype=float, ndmin=2, comments=None)
        if table.shape == (len(rows), n_channels):
            return table
    except ValueError:
        pass
    for row, ln in zip(rows, row_lines):
        toks = row.split()
        if len(toks) != n_channels:
            raise BVHError(
                f"frame has {len(toks)} numbers, the hierarchy declares {n_channels} channels", file=path, line=ln
            )
        for t in toks:
            try:
                float(t)
            except ValueError:
                raise BVHError(f"value {_q(t)} is not a number", file=path, line=ln) from None
    # float() accepted every token but numpy did not: read row by row.
    return np.array([[float(t) for t in r.split()] for r in rows])


_AXES = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}


def _rotate_columns(m: np.ndarray, axis: str, deg: np.ndarray) -> None:
    """``m <- m @ R_axis(deg)`` in place, for ``m`` of shape ``(n, 3, 3)``.

    Right-multiplying by a rotation about a principal axis mixes just two
    columns; doing that directly is several times faster than a batched
    3x3 product (``np.matmul`` loops over the tiny matrices one by one).
    """
    j, k = _AXES[axis]
    a = np.radians(deg)[:, None]
    c, s = np.cos(a), np.sin(a)
    mj = m[:, :, j].copy()
    mk = m[:, :, k]
    m[:, :, j] = mj * c + mk * s
    m[:, :, k] = mk * c - mj * s


def forward_kinematics(clip: Clip, frames: slice | np.ndarray | None = None) -> Pose:
    """World position and rotation of every joint at every frame.

    Vectorised over frames: one pass over the joints, each a few batched
    3x3 products, written into joint-major arrays (returned as frame-major
    views, so ``positions[:, j]`` is contiguous).

    Args:
        clip: The clip.
        frames: Which frames (default: all).

    Returns:
        The pose of every joint (End Sites included) at each selected frame.
    """
    motion = clip.motion if frames is None else clip.motion[frames]
    n = motion.shape[0]
    nj = len(clip.joints)
    pos = np.empty((nj, n, 3))
    rots: list[np.ndarray] = []
    for ji, joint in enumerate(clip.joints):
        offset = np.asarray(joint.offset, dtype=float)
        trans = None
        rotations: list[tuple[str, np.ndarray]] = []
        for ci, ch in enumerate(joint.channels):
            col = motion[:, joint.first_channel + ci]
            if ch.endswith("position"):
                # A position channel replaces that component of the offset
                # (Blender's and bvhio's reading of the format).
                if trans is None:
                    trans = np.tile(offset, (n, 1))
                trans[:, "XYZ".index(ch[0])] = col
            else:
                rotations.append((ch[0], col))
        if joint.parent < 0:
            pos[ji] = offset if trans is None else trans
            prot = np.broadcast_to(np.eye(3), (n, 3, 3))
        else:
            prot = rots[joint.parent]
            if trans is None:
                step = prot @ offset  # (n, 3): the offset is the same in every frame
            else:
                step = np.einsum("nij,nj->ni", prot, trans)
            pos[ji] = pos[joint.parent] + step
        if not rotations:
            rots.append(prot)  # the parent's frame, shared (never written to)
            continue
        # World rotation = parent's @ R1 @ R2 @ R3, channel order, applied in place.
        own = np.array(prot)
        for axis, col in rotations:
            _rotate_columns(own, axis, col)
        rots.append(own)
    return Pose(pos.transpose(1, 0, 2), tuple(rots))
