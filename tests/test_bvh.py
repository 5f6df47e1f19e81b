"""BVH reading and forward kinematics, against bvhio and against analytic poses."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLIP_NAMES, clip_path
from scipy.spatial.transform import Rotation

from solver.bvh import forward_kinematics, parse_bvh, read_bvh


@pytest.mark.parametrize("name", CLIP_NAMES)
def test_fk_matches_bvhio_on_real_clips(name):
    """World positions and rotations equal bvhio's at sampled frames.

    bvhio computes in float32 (PyGLM vec3/quat), whose resolution at 100 units
    is about 1e-5; so positions are compared relative to the skeleton's size
    (1e-6) and rotations to 1e-5. bvhio re-expresses each joint in a rest
    frame of its own (bone along +Y), so its world rotation is ours times a
    constant per joint; we compare the rotation *from frame 0*, ``R(f) R(0)^T``,
    which that constant cancels from.
    """
    bvhio = pytest.importorskip("bvhio")
    path = clip_path(name)
    clip = read_bvh(path)
    pose = forward_kinematics(clip)
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    assert len(layout) == sum(not j.is_end_site for j in clip.joints)
    size = float(np.ptp(pose.positions[1].reshape(-1, 3), axis=0).max())
    worst_p = worst_r = 0.0
    ref: dict[int, np.ndarray] = {}
    for frame in sorted({0, 1, clip.n_frames // 2, clip.n_frames - 1}):
        root.loadPose(frame)
        for joint, _, _ in layout:
            i = clip.index(joint.Name)
            worst_p = max(worst_p, float(np.abs(np.array(joint.PositionWorld) - pose.positions[frame, i]).max()))
            q = joint.RotationWorld  # glm quat (w, x, y, z)
            mat = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
            ref.setdefault(i, mat)
            theirs = mat @ ref[i].T
            ours = pose.rotations[frame, i] @ pose.rotations[0, i].T
            worst_r = max(worst_r, float(np.abs(theirs - ours).max()))
    assert worst_p / size < 1e-6, (worst_p, size)
    assert worst_r < 1e-5


def test_fk_analytic_two_joints_any_channel_order():
    text = """HIERARCHY
ROOT a
{
  OFFSET 1 2 3
  CHANNELS 6 Yrotation Xposition Zrotation Yposition Zposition Xrotation
  JOINT b
  {
    OFFSET 0 2 0
    CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 0 5
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0 0 0 0 0 0 0
90 10 0 20 30 0 0 2 0 90 0 0
"""
    clip = parse_bvh(text)
    assert clip.frame_time == 0.5 and clip.n_frames == 2
    assert clip.names == ("a", "b", "b/EndSite")
    pose = forward_kinematics(clip)
    # Frame 0: positions replace the offset where a position channel exists.
    np.testing.assert_allclose(pose.positions[0], [[0, 0, 0], [0, 0, 0], [0, 0, 5]], atol=1e-12)
    # Frame 1: root at (10, 20, 30) rotated Ry(90); child at local (0, 2, 0) rotated Rx(90).
    ry = Rotation.from_euler("Y", 90, degrees=True).as_matrix()
    rx = Rotation.from_euler("X", 90, degrees=True).as_matrix()
    p_b = np.array([10, 20, 30]) + ry @ np.array([0, 2, 0])
    p_end = p_b + ry @ rx @ np.array([0, 0, 5])
    np.testing.assert_allclose(pose.positions[1], [[10, 20, 30], p_b, p_end], atol=1e-12)
    np.testing.assert_allclose(pose.rotations[1, 1], ry @ rx, atol=1e-12)


def test_rotation_order_is_channel_order():
    def one(order: str) -> np.ndarray:
        chans = " ".join(f"{c}rotation" for c in order)
        vals = {"X": 30.0, "Y": 45.0, "Z": 60.0}
        text = (f"HIERARCHY\nROOT r\n{{\nOFFSET 0 0 0\nCHANNELS 3 {chans}\nEnd Site\n{{\nOFFSET 1 0 0\n}}\n}}\n"
                f"MOTION\nFrames: 1\nFrame Time: 0.1\n{' '.join(str(vals[c]) for c in order)}\n")
        return forward_kinematics(parse_bvh(text)).rotations[0, 0]

    for order in ("XYZ", "ZYX", "YXZ", "ZXY"):
        expected = Rotation.from_euler(order, [{"X": 30, "Y": 45, "Z": 60}[c] for c in order], degrees=True)
        np.testing.assert_allclose(one(order), expected.as_matrix(), atol=1e-12)


def test_line_ends_tabs_and_channel_permutation_do_not_matter():
    raw = clip_path("07_01").read_text()
    assert "\r\n" in clip_path("07_01").read_bytes().decode()
    base = forward_kinematics(parse_bvh(raw))
    lf_spaces = raw.replace("\r\n", "\n").replace("\t", "    ")
    np.testing.assert_array_equal(forward_kinematics(parse_bvh(lf_spaces)).positions, base.positions)
    cr_only = raw.replace("\r\n", "\r")
    np.testing.assert_array_equal(forward_kinematics(parse_bvh(cr_only)).positions, base.positions)
    # Reorder the root's 6 channels (rotation order kept) and the numbers with them.
    old = "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
    new = "CHANNELS 6 Zrotation Xposition Yrotation Yposition Xrotation Zposition"
    perm = [3, 0, 4, 1, 5, 2]
    head, motion = raw.split("MOTION")
    lines = motion.strip().splitlines()
    rows = [ln.split() for ln in lines[2:]]
    rows = [[r[k] for k in perm] + r[6:] for r in rows]
    text = head.replace(old, new) + "MOTION\n" + "\n".join(lines[:2] + [" ".join(r) for r in rows]) + "\n"
    np.testing.assert_allclose(forward_kinematics(parse_bvh(text)).positions, base.positions, atol=1e-12)


def test_end_sites_and_counts_on_real_clips():
    clip = read_bvh(clip_path("07_01"))
    assert clip.n_frames == 317 and abs(clip.frame_time - 1 / 120) < 1e-6
    assert sum(not j.is_end_site for j in clip.joints) == 31
    assert clip.motion.shape == (317, 96)
    cc = read_bvh(clip_path("002_01"))
    assert cc.joints[0].name == "RL_BoneRoot" and cc.motion.shape == (171, 306)
