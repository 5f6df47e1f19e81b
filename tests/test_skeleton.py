"""Limb finding by names (CMU, CC, Mixamo, joint-named), by topology, by mapping; the body frame."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import clip_path, synthetic_walker

from solver.bvh import forward_kinematics, parse_bvh, read_bvh
from cadgen_base.errors import LimbNotFoundError
from solver.skeleton import body_frame, find_limbs, find_limbs_by_name, find_limbs_by_topology

CMU = {
    "left_arm": ("LeftArm", "LeftForeArm", "LeftHand"),
    "right_arm": ("RightArm", "RightForeArm", "RightHand"),
    "left_leg": ("LeftUpLeg", "LeftLeg", "LeftFoot"),
    "right_leg": ("RightUpLeg", "RightLeg", "RightFoot"),
}
CC = {
    "left_arm": ("CC_Base_L_Upperarm", "CC_Base_L_Forearm", "CC_Base_L_Hand"),
    "right_arm": ("CC_Base_R_Upperarm", "CC_Base_R_Forearm", "CC_Base_R_Hand"),
    "left_leg": ("CC_Base_L_Thigh", "CC_Base_L_Calf", "CC_Base_L_Foot"),
    "right_leg": ("CC_Base_R_Thigh", "CC_Base_R_Calf", "CC_Base_R_Foot"),
}


def _rename(text: str, mapping: dict[str, str]) -> str:
    def sub(m: re.Match) -> str:
        return m.group(1) + mapping.get(m.group(2), m.group(2))

    return re.sub(r"((?:ROOT|JOINT)[ \t]+)(\S+)", sub, text)


def _limbs(text: str):
    clip = parse_bvh(text)
    return find_limbs(clip, forward_kinematics(clip))


@pytest.mark.parametrize("name,expected", [("07_01", CMU), ("09_01", CMU), ("23_15", CMU), ("002_01", CC),
                                           ("005_03", CC)])
def test_names_on_real_rigs(name, expected):
    clip = read_bvh(clip_path(name))
    limbs = find_limbs_by_name(clip)
    assert {k: v.joint_names for k, v in limbs.items()} == expected


def test_mixamo_prefix():
    text = clip_path("07_01").read_text()
    names = re.findall(r"(?:ROOT|JOINT)[ \t]+(\S+)", text)
    limbs = _limbs(_rename(text, {n: f"mixamorig:{n}" for n in names}))
    assert limbs["left_leg"].joint_names == tuple(f"mixamorig:{n}" for n in CMU["left_leg"])
    assert limbs["right_arm"].joint_names == tuple(f"mixamorig:{n}" for n in CMU["right_arm"])


def test_joint_named_exporter():
    # Joints named after the joint, not the bone: LeftShoulder is the upper arm's start.
    ren = {}
    for side in ("Left", "Right"):
        ren.update({f"{side}Shoulder": f"{side}Collar", f"{side}Arm": f"{side}Shoulder",
                    f"{side}ForeArm": f"{side}Elbow", f"{side}Hand": f"{side}Wrist",
                    f"{side}UpLeg": f"{side}Hip", f"{side}Leg": f"{side}Knee", f"{side}Foot": f"{side}Ankle"})
    limbs = _limbs(_rename(clip_path("07_01").read_text(), ren))
    assert limbs["left_arm"].joint_names == ("LeftShoulder", "LeftElbow", "LeftWrist")
    assert limbs["right_leg"].joint_names == ("RightHip", "RightKnee", "RightAnkle")
    assert all(limb.source == "names" for limb in limbs.values())


@pytest.mark.parametrize("name,expected", [("07_01", CMU), ("002_01", CC)])
def test_topology_finds_the_same_joints_without_names(name, expected):
    text = clip_path(name).read_text()
    names = re.findall(r"(?:ROOT|JOINT)[ \t]+(\S+)", text)
    anon = {n: f"j{i:03d}" for i, n in enumerate(names)}
    clip = parse_bvh(_rename(text, anon))
    assert find_limbs_by_name(clip) == {}
    limbs = find_limbs(clip, forward_kinematics(clip))
    back = {v: k for k, v in anon.items()}
    for chain, joints in expected.items():
        assert limbs[chain].source == "topology"
        assert tuple(back[j] for j in limbs[chain].joint_names) == joints, chain


def test_mapping_overrides_and_bad_mapping_lists_names():
    clip = read_bvh(clip_path("07_01"))
    pose = forward_kinematics(clip)
    limbs = find_limbs(clip, pose, {"left_arm": ("LeftShoulder", "LeftArm", "LeftForeArm")})
    assert limbs["left_arm"].source == "mapping" and limbs["left_arm"].joint_names[0] == "LeftShoulder"
    with pytest.raises(LimbNotFoundError) as info:
        find_limbs(clip, pose, {"left_arm": ("Nope", "LeftArm", "LeftForeArm")}, "design.json")
    msg = str(info.value)
    assert msg.startswith("design.json: motion.limbs.left_arm: ") and "LeftForeArm" in msg and "Hips" in msg


def test_no_limbs_error_lists_joint_names():
    text = "HIERARCHY\nROOT only\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nJOINT child\n{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 0 0\n"
    clip = parse_bvh(text, "tiny.bvh")
    with pytest.raises(LimbNotFoundError, match=r"joints seen: only, child"):
        find_limbs(clip, forward_kinematics(clip))


@pytest.mark.parametrize("name", ["07_01", "002_01", "005_03"])
def test_body_frame_is_orthonormal_and_y_up(name):
    clip = read_bvh(clip_path(name))
    pose = forward_kinematics(clip)
    body = body_frame(clip, pose, find_limbs(clip, pose))
    np.testing.assert_allclose(body.up, [0, 1, 0])
    m = body.matrices()
    np.testing.assert_allclose(m @ m.transpose(0, 2, 1), np.broadcast_to(np.eye(3), m.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-9)


def test_walk_forward_is_direction_of_travel():
    clip = read_bvh(clip_path("07_01"))
    pose = forward_kinematics(clip)
    body = body_frame(clip, pose, find_limbs(clip, pose))
    travel = pose.positions[-1, 0] - pose.positions[1, 0]
    travel[1] = 0
    assert float(np.mean(body.forward[1:] @ (travel / np.linalg.norm(travel)))) > 0.9


def test_z_up_clip_gets_z_up_frame():
    # Wrap the synthetic walker in a root that turns Y-up into Z-up.
    text = synthetic_walker()
    head, motion = text.split("MOTION\n")
    body = head.replace("HIERARCHY\nROOT Hips\n", "HIERARCHY\nROOT World\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xrotation Yrotation Zrotation\nJOINT Hips\n", 1) + "}\n"
    lines = motion.splitlines()
    rows = ["90 0 0 " + r for r in lines[2:]]
    clip = parse_bvh(body + "MOTION\n" + "\n".join(lines[:2] + rows) + "\n")
    pose = forward_kinematics(clip)
    frame = body_frame(clip, pose, find_limbs(clip, pose))
    np.testing.assert_allclose(frame.up, [0, 0, 1])


def test_topology_on_synthetic_walker_sides():
    clip = parse_bvh(synthetic_walker())
    limbs = find_limbs_by_topology(clip, forward_kinematics(clip))
    assert limbs["left_leg"].joint_names == ("LeftUpLeg", "LeftLeg", "LeftFoot")
    assert limbs["left_arm"].joint_names == ("LeftArm", "LeftForeArm", "LeftHand")
