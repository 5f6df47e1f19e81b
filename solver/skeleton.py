"""Finding the limbs of a humanoid skeleton and the body's frame.

A limb (chain) is three joints: ``J1`` (shoulder or hip), ``J2`` (elbow or
knee) and ``J3`` (wrist or ankle); its two bones are ``J1->J2`` and
``J2->J3``. Limbs are found, in this order of precedence:

1. an explicit mapping (from design.json);
2. joint-name patterns covering CMU/MotionBuilder (``LeftUpLeg``), Mixamo
   (``mixamorig:LeftUpLeg``), Reallusion CC (``CC_Base_L_Thigh``), Blender
   (``thigh.L``) and exporters that name joints rather than bones
   (``LeftHip``, ``LeftKnee``, ``LeftShoulder`` for the upper arm);
3. the skeleton's topology: the two largest mirror-symmetric branch pairs
   are the legs (nearer the root) and the arms; along each branch the two
   longest consecutive straight segments are the two bones.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

import numpy as np

from solver.bvh import Clip, Pose
from cadgen_base.errors import LimbNotFoundError

ChainName = Literal["left_arm", "right_arm", "left_leg", "right_leg"]
CHAIN_NAMES: tuple[ChainName, ...] = ("left_arm", "right_arm", "left_leg", "right_leg")
BONE_NAMES: dict[str, tuple[str, str]] = {
    "arm": ("upper_arm", "forearm"),
    "leg": ("thigh", "shin"),
}

# Part names after side markers and rig prefixes are stripped, lower case.
_PROXIMAL = {
    "arm": (("upperarm", "arm", "humerus", "uparm"), ("shoulder",)),
    "leg": (("upleg", "thigh", "upperleg", "femur"), ("hip",)),
}
_MIDDLE = {
    "arm": ("forearm", "lowerarm", "elbow", "radius", "ulna", "loarm"),
    "leg": ("leg", "calf", "shin", "lowerleg", "knee", "tibia", "loleg"),
}
_DISTAL = {
    "arm": ("hand", "wrist"),
    "leg": ("foot", "ankle"),
}
_IGNORE = re.compile(r"twist|share|roll|helper|nub|(^|[_.\- ])ik|pole|target|endsite|[_.\- ]end$", re.I)
_PREFIX = re.compile(r"^(cc_base_|bip0*1[ _]?|def[-_]|org[-_]|mch[-_])", re.I)


@dataclass(frozen=True)
class Limb:
    """The three joints of one limb.

    Attributes:
        name: ``left_arm``, ``right_arm``, ``left_leg`` or ``right_leg``.
        joints: Indices of J1, J2, J3 in the clip.
        joint_names: Their names.
        source: ``mapping``, ``names`` or ``topology``.
    """

    name: ChainName
    joints: tuple[int, int, int]
    joint_names: tuple[str, str, str]
    source: Literal["mapping", "names", "topology"]

    @property
    def kind(self) -> Literal["arm", "leg"]:
        """``arm`` or ``leg``."""
        return "arm" if self.name.endswith("arm") else "leg"

    @property
    def bone_names(self) -> tuple[str, str]:
        """Names of the two bones (``upper_arm``/``forearm`` or ``thigh``/``shin``)."""
        return BONE_NAMES[self.kind]


@dataclass(frozen=True, eq=False)
class BodyFrame:
    """The body's axes at every frame, in world coordinates.

    The frame is right-handed: ``forward = left x up``. Sagittal planes have
    normal ``left``, coronal planes normal ``forward``, transverse planes
    normal ``up``.

    Attributes:
        up: Shape ``(3,)``, constant over the clip (the clip's vertical).
        left: Shape ``(frames, 3)``, from the hip and shoulder joints,
            smoothed over about one second so the pelvis' sway is not taken
            for a turn.
        forward: Shape ``(frames, 3)``.
    """

    up: np.ndarray
    left: np.ndarray
    forward: np.ndarray

    def matrices(self) -> np.ndarray:
        """World-to-body rotations, shape ``(frames, 3, 3)``, rows forward, left, up."""
        up = np.broadcast_to(self.up, self.left.shape)
        return np.stack([self.forward, self.left, up], axis=1)


def _split_name(name: str) -> tuple[str | None, str]:
    """Side (``L``/``R``/None) and bare part name of a joint name."""
    base = name.split(":")[-1].split("|")[-1]
    base = _PREFIX.sub("", base)
    side = None
    rest = base
    patterns = (
        (r"^left[ _.\-]?", "L"),
        (r"^right[ _.\-]?", "R"),
        (r"[ _.\-]?left$", "L"),
        (r"[ _.\-]?right$", "R"),
        (r"^l[ _.\-]", "L"),
        (r"^r[ _.\-]", "R"),
        (r"[ _.\-]l$", "L"),
        (r"[ _.\-]r$", "R"),
    )
    for pat, s in patterns:
        m = re.search(pat, rest, re.I)
        if m:
            side, rest = s, rest[: m.start()] + rest[m.end():]
            break
    else:
        # camel case "LThigh", "RUpperArm"
        m = re.match(r"^([LR])(?=[A-Z])", rest)
        if m:
            side, rest = m.group(1), rest[1:]
    part = re.sub(r"[ _.\-0-9]", "", rest).lower()
    return side, part


def _descendants(clip: Clip, i: int) -> list[int]:
    out: list[int] = []
    stack = clip.children(i)
    while stack:
        k = stack.pop()
        out.append(k)
        stack.extend(clip.children(k))
    return out


class _Tree:
    """Per-joint facts of a hierarchy, each computed in one pass (parents precede children in a Clip).

    Attributes:
        depth: Joints between each joint and the root.
        size: Joints in each subtree, itself included.
        shape: An id per subtree topology (names ignored): equal ids, equal shapes.
        first, last: Pre-order span, so ``k`` is in ``i``'s subtree iff ``first[i] <= first[k] <= last[i]``.
    """

    def __init__(self, clip: Clip) -> None:
        n = len(clip.joints)
        self.depth = [0] * n
        for k, j in enumerate(clip.joints):
            if j.parent >= 0:
                self.depth[k] = self.depth[j.parent] + 1
        self.size = [1] * n
        self.shape = [0] * n
        ids: dict[tuple[int, ...], int] = {}
        for k in range(n - 1, -1, -1):
            kids = clip.children(k)
            self.size[k] += sum(self.size[c] for c in kids)
            self.shape[k] = ids.setdefault(tuple(sorted(self.shape[c] for c in kids)), len(ids))
        self.first = [0] * n
        self.last = [0] * n
        order = 0
        stack: list[tuple[int, bool]] = [(r, False) for r in range(n) if clip.joints[r].parent < 0]
        while stack:
            k, done = stack.pop()
            if done:
                self.last[k] = order - 1
                continue
            self.first[k] = order
            order += 1
            stack.append((k, True))
            stack.extend((c, False) for c in reversed(clip.children(k)))

    def inside(self, k: int, i: int) -> bool:
        """Whether joint ``k`` is a strict descendant of ``i``."""
        return self.first[i] < self.first[k] <= self.last[i]


def _main_child(clip: Clip, i: int, kind: str) -> int | None:
    """The joint that ends the bone starting at ``i`` (wrist, ankle, or the longest child)."""
    kids = clip.children(i)
    for k in _descendants(clip, i):
        side, part = _split_name(clip.joints[k].name)
        if part in _DISTAL[kind] and not _IGNORE.search(clip.joints[k].name):
            return k
    kids = [k for k in kids if not _IGNORE.search(clip.joints[k].name) or clip.joints[k].is_end_site]
    if not kids:
        return None
    return max(kids, key=lambda k: float(np.linalg.norm(clip.joints[k].offset)))


def find_limbs_by_name(clip: Clip) -> dict[ChainName, Limb]:
    """Limbs found by joint-name patterns; chains not found are left out."""
    parts: list[tuple[int, str | None, str]] = []
    for i, j in enumerate(clip.joints):
        if j.is_end_site or _IGNORE.search(j.name.split(":")[-1]):
            continue
        side, part = _split_name(j.name)
        parts.append((i, side, part))
    found: dict[ChainName, Limb] = {}
    tree = _Tree(clip)
    for side, prefix in (("L", "left"), ("R", "right")):
        for kind in ("arm", "leg"):
            primary, fallback = _PROXIMAL[kind]
            done = False
            for names in (primary, fallback):
                for i, s, p in parts:
                    if s != side or p not in names:
                        continue
                    mids = [k for k, s2, p2 in parts if s2 == side and p2 in _MIDDLE[kind] and tree.inside(k, i)]
                    if not mids:
                        continue
                    mid = min(mids, key=lambda k: tree.depth[k])
                    end = _main_child(clip, mid, kind)
                    if end is None:
                        continue
                    name: ChainName = f"{prefix}_{kind}"  # type: ignore[assignment]
                    found[name] = Limb(
                        name, (i, mid, end), tuple(clip.joints[k].name for k in (i, mid, end)), "names"  # type: ignore[arg-type]
                    )
                    done = True
                    break
                if done:
                    break
    return found


_MAX_PATH = 40  # joints followed down a limb branch: a real limb (clavicle to fingertip) has under 20


def _straight_chain(pos: np.ndarray, path: list[int]) -> tuple[int, int, int] | None:
    """Pick J1, J2, J3 on ``path`` (root of a limb branch to its tip).

    The two bones are straight (at every frame, a bone's chord is at least
    99.5% of the segments in between: inline twist joints are skipped, a
    bend such as clavicle to upper arm is not), and maximise the two bones'
    length minus what is left of the path beyond J3: the limb ends where
    only the short hand or foot remains, so the clavicle is not taken for
    the upper arm even where it is longer than the forearm.
    """
    n = len(path)
    p = pos[:, path]  # (F, n, 3)
    seg = np.linalg.norm(np.diff(p, axis=1), axis=2)  # (F, n-1)
    cum = np.concatenate([np.zeros((p.shape[0], 1)), np.cumsum(seg, axis=1)], axis=1)

    def chord(a: int, b: int) -> float:
        c = np.linalg.norm(p[:, b] - p[:, a], axis=1)
        arc = cum[:, b] - cum[:, a]
        if np.mean(c) < 1e-9 or np.any(c < 0.995 * arc - 1e-9):
            return -1.0
        return float(np.mean(c))

    chords = {(a, b): chord(a, b) for b in range(1, n) for a in range(b)}  # each once, not once per triple
    rests = [float(np.mean(cum[:, -1] - cum[:, c])) for c in range(n)]
    best, best_len = None, -np.inf
    for b in range(1, n - 1):
        for a in range(b):
            la = chords[(a, b)]
            if la <= 0:
                continue
            for c in range(b + 1, n):
                lc = chords[(b, c)]
                if lc <= 0:
                    continue
                rest = rests[c]
                if la + lc - rest > best_len:
                    best, best_len = (path[a], path[b], path[c]), la + lc - rest
    return best


def find_limbs_by_topology(clip: Clip, pose: Pose) -> dict[ChainName, Limb]:
    """Limbs found from the skeleton's shape alone (names ignored).

    The two largest pairs of mirror-symmetric sibling branches are taken as
    legs (the pair nearer the root) and arms. Left and right are decided so
    that the toes, or failing those the direction of travel, point forward.
    """
    tree = _Tree(clip)
    sizes = tree.size
    pairs: list[tuple[int, int, int]] = []  # (size, a, b)
    for i in range(len(clip.joints)):
        # Siblings of one shape, paired in file order: linear in joints however many siblings there are.
        groups: dict[int, list[int]] = {}
        for k in clip.children(i):
            if sizes[k] >= 3:
                groups.setdefault(tree.shape[k], []).append(k)
        for same in groups.values():
            pairs += [(sizes[same[x]], same[x], same[x + 1]) for x in range(0, len(same) - 1, 2)]
    # Keep the largest pairs that are not inside one another.
    pairs.sort(reverse=True)
    chosen: list[tuple[int, int, int]] = []
    for s, a, b in pairs:
        if not any(tree.inside(a, c[1]) or tree.inside(a, c[2]) for c in chosen):
            chosen.append((s, a, b))
        if len(chosen) == 2:
            break
    if len(chosen) < 2:
        return {}
    legs, arms = sorted(chosen, key=lambda c: tree.depth[c[1]])
    pos = pose.positions

    def chain_of(branch: int) -> tuple[int, int, int] | None:
        path = [branch]
        while clip.children(path[-1]) and len(path) < _MAX_PATH:
            path.append(max(clip.children(path[-1]), key=lambda k: (sizes[k], np.linalg.norm(clip.joints[k].offset))))
        return _straight_chain(pos, path)

    chains: dict[str, tuple[tuple[int, int, int], tuple[int, int, int]]] = {}
    for kind, (_, a, b) in (("leg", legs), ("arm", arms)):
        ca, cb = chain_of(a), chain_of(b)
        if ca is None or cb is None:
            return {}
        chains[kind] = (ca, cb)

    # Decide which side is left: left x up must point forward.
    (la, lb) = chains["leg"]
    (aa, ab) = chains["arm"]
    hips_mid = 0.5 * (pos[:, la[0]] + pos[:, lb[0]])
    chest_mid = 0.5 * (pos[:, aa[0]] + pos[:, ab[0]])
    up = _snap_axis(np.mean(chest_mid - hips_mid, axis=0))
    side = np.mean(pos[:, la[0]] - pos[:, lb[0]], axis=0)
    fwd_guess = _forward_guess(clip, pos, la, lb, up)
    # With 'a' taken as left, forward = left x up.
    a_is_left = float(np.dot(np.cross(side, up), fwd_guess)) > 0
    side_arm = np.mean(pos[:, aa[0]] - pos[:, ab[0]], axis=0)
    arm_a_with_leg_a = float(np.dot(side_arm, side)) > 0
    legs_lr = (la, lb) if a_is_left else (lb, la)
    arms_lr = (aa, ab) if (a_is_left == arm_a_with_leg_a) else (ab, aa)
    out: dict[ChainName, Limb] = {}
    for nm, js in (
        ("left_leg", legs_lr[0]),
        ("right_leg", legs_lr[1]),
        ("left_arm", arms_lr[0]),
        ("right_arm", arms_lr[1]),
    ):
        out[nm] = Limb(nm, js, tuple(clip.joints[k].name for k in js), "topology")  # type: ignore[arg-type]
    return out


def _forward_guess(clip: Clip, pos: np.ndarray, la: tuple[int, int, int], lb: tuple[int, int, int], up: np.ndarray) -> np.ndarray:
    """A rough forward direction: from ankle to toes, else the way the root travels."""
    v = np.zeros(3)
    for chain in (la, lb):
        ankle = chain[2]
        toes = _descendants(clip, ankle)
        if toes:
            far = max(toes, key=lambda k: float(np.mean(np.linalg.norm(pos[:, k] - pos[:, ankle], axis=1))))
            v += np.mean(pos[:, far] - pos[:, ankle], axis=0)
    v -= np.dot(v, up) * up
    if np.linalg.norm(v) < 1e-9:
        v = pos[-1, 0] - pos[0, 0]
        v -= np.dot(v, up) * up
    return v


def _snap_axis(v: np.ndarray, max_deg: float = 30.0) -> np.ndarray:
    """``v`` normalised, snapped to the nearest world axis if within ``max_deg``."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if n < 1e-12:
        return np.array([0.0, 1.0, 0.0])
    v = v / n
    k = int(np.argmax(np.abs(v)))
    axis = np.zeros(3)
    axis[k] = np.sign(v[k])
    if np.degrees(np.arccos(np.clip(abs(v[k]), -1, 1))) <= max_deg:
        return axis
    return v


def _joint_list(names: list[str], most: int = 40) -> str:
    """The joint names for an error message, cut to a readable length."""
    shown = ", ".join(n if len(n) <= 40 else n[:37] + "..." for n in names[:most])
    return shown + (f", ... ({len(names) - most} more, {len(names)} in all)" if len(names) > most else "")


def find_limbs(
    clip: Clip,
    pose: Pose,
    mapping: dict[str, tuple[str, str, str]] | None = None,
    mapping_file: str | None = None,
) -> dict[ChainName, Limb]:
    """Find all four limbs.

    Args:
        clip: The clip.
        pose: Its forward kinematics (used by the topology fallback).
        mapping: Optional ``{chain: (J1, J2, J3)}`` joint names that override
            the automatic search for those chains.
        mapping_file: Where the mapping came from, for error messages.

    Returns:
        One :class:`Limb` per chain name.

    Raises:
        LimbNotFoundError: A mapped joint does not exist, or a limb cannot be
            found; the message lists the joint names seen.
    """
    limbs: dict[ChainName, Limb] = {}
    names = _joint_list([j.name for j in clip.joints if not j.is_end_site])
    for chain, joint_names in (mapping or {}).items():
        if chain not in CHAIN_NAMES:
            raise LimbNotFoundError(
                f"unknown chain {chain!r}, expected one of {', '.join(CHAIN_NAMES)}",
                file=mapping_file,
                field=f"motion.limbs.{chain}",
            )
        idx = []
        for jn in joint_names:
            try:
                idx.append(clip.index(jn))
            except KeyError:
                raise LimbNotFoundError(
                    f"joint {jn[:40]!r} is not in {clip.path}; joints seen: {names}",
                    file=mapping_file,
                    field=f"motion.limbs.{chain}",
                ) from None
        limbs[chain] = Limb(chain, tuple(idx), tuple(joint_names), "mapping")  # type: ignore[arg-type]
    by_name = find_limbs_by_name(clip)
    for chain in CHAIN_NAMES:
        if chain not in limbs and chain in by_name:
            limbs[chain] = by_name[chain]
    if len(limbs) < 4:
        topo = find_limbs_by_topology(clip, pose)
        for chain in CHAIN_NAMES:
            if chain not in limbs and chain in topo:
                limbs[chain] = topo[chain]
    missing = [c for c in CHAIN_NAMES if c not in limbs]
    if missing:
        raise LimbNotFoundError(
            f"cannot find {', '.join(missing)} (give motion.limbs in design.json); joints seen: {names}",
            file=clip.path,
        )
    return limbs


def body_frame(clip: Clip, pose: Pose, limbs: dict[ChainName, Limb]) -> BodyFrame:
    """The body's up, left and forward axes at every frame.

    Up is the mean direction from the hips to the shoulders over the clip,
    snapped to a world axis when within 30 degrees (mocap is recorded upright).
    Left is the sum of the right-to-left hip and shoulder vectors (their yaw
    sway cancels in gait), made horizontal and smoothed over about a second.
    """
    pos = pose.positions
    lh, rh = pos[:, limbs["left_leg"].joints[0]], pos[:, limbs["right_leg"].joints[0]]
    ls, rs = pos[:, limbs["left_arm"].joints[0]], pos[:, limbs["right_arm"].joints[0]]
    up = _snap_axis(np.mean(0.5 * (ls + rs) - 0.5 * (lh + rh), axis=0))

    def unit(v: np.ndarray) -> np.ndarray:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        return v / np.maximum(n, 1e-12)

    left = unit(lh - rh) + unit(ls - rs)
    left -= np.outer(left @ up, up)
    window = max(1, int(round(1.0 / clip.frame_time)))
    if window > 1 and left.shape[0] > 1:
        kernel = np.ones(min(window, left.shape[0])) / min(window, left.shape[0])
        # Edge-normalised moving average.
        num = np.stack([np.convolve(left[:, k], kernel, mode="same") for k in range(3)], axis=1)
        den = np.convolve(np.ones(left.shape[0]), kernel, mode="same")[:, None]
        left = num / den
    left = unit(left)
    forward = unit(np.cross(left, up))
    return BodyFrame(up, left, forward)
