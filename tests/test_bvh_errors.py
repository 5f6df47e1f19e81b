"""Bad BVH input: one BVHError naming file and line, never another exception."""

from __future__ import annotations

import re

import pytest
from conftest import clip_path
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cadgen.cli import main
from solver.bvh import parse_bvh
from cadgen_base.errors import BVHError, CadgenError

GOOD = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT LeftUpLeg
\t{
\t\tOFFSET 1 -1 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -4 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0083333
0 9 0 0 0 0 0 0 0
0 9 0 0 0 0 0 0 10
0 9 0 0 0 0 0 0 20
"""


def test_good_parses():
    clip = parse_bvh(GOOD, "good.bvh")
    assert clip.n_frames == 3 and clip.motion.shape == (3, 9)


CASES = {
    "truncated_frames": (GOOD.rsplit("0 9 0", 1)[0], 20, "truncated"),
    "truncated_hierarchy": (GOOD.split("\tJOINT")[0], 5, "ends inside the hierarchy"),
    "too_few_numbers": (GOOD.replace("0 9 0 0 0 0 0 0 10", "0 9 0 0 0 0 0 10"), 20, "has 8 numbers"),
    "too_many_numbers": (GOOD.replace("0 9 0 0 0 0 0 0 10", "0 9 0 0 0 0 0 0 10 1"), 20, "has 10 numbers"),
    "non_numeric": (GOOD.replace("0 9 0 0 0 0 0 0 20", "0 9 0 0 0 abc 0 0 20"), 21, "'abc' is not a number"),
    "nan": (GOOD.replace("0 9 0 0 0 0 0 0 20", "0 9 0 0 nan 0 0 0 20"), 21, "not finite"),
    "no_motion": (GOOD.split("MOTION")[0], 15, "no MOTION"),
    "zero_frames": (GOOD.replace("Frames: 3", "Frames: 0"), 17, "0 frames"),
    "unknown_channel": (GOOD.replace("Zrotation Yrotation Xrotation\n\t\tEnd", "Zrotation Yrotation Wrotation\n\t\tEnd"), 9, "unknown channel 'Wrotation'"),
    "bad_offset": (GOOD.replace("OFFSET 1 -1 0", "OFFSET 1 x 0"), 8, "expected a number"),
    "extra_frame": (GOOD + "0 9 0 0 0 0 0 0 30\n", 22, "more frame lines"),
    "bad_frame_time": (GOOD.replace("Frame Time: 0.0083333", "Frame Time: -1"), 18, "positive"),
    "no_hierarchy": ("ROOT x\n", 1, "expected HIERARCHY"),
    "empty": ("", 1, "empty"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_names_file_and_line(case):
    text, line, fragment = CASES[case]
    with pytest.raises(BVHError) as info:
        parse_bvh(text, "bad.bvh")
    assert info.value.file == "bad.bvh"
    assert info.value.line == line, str(info.value)
    assert fragment in str(info.value)
    assert str(info.value).startswith(f"bad.bvh:{line}: ")


@pytest.mark.parametrize("case", ["truncated_frames", "nan", "unknown_channel", "no_motion"])
def test_cli_one_line_error_exit_2(case, tmp_path, capsys):
    path = tmp_path / f"{case}.bvh"
    path.write_text(CASES[case][0])
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.match(rf"cadgen: error: {re.escape(str(path))}:\d+: ", err)


def test_cli_missing_file(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "nope.bvh")]) == 2
    err = capsys.readouterr().err
    assert "nope.bvh" in err and "cannot read" in err


def test_cli_too_short_for_a_cycle(tmp_path, capsys):
    path = tmp_path / "short.bvh"
    text = clip_path("07_01").read_text().replace("\r\n", "\n")
    head, motion = text.split("MOTION\n")
    lines = motion.splitlines()
    path.write_text(head + "MOTION\nFrames: 40\n" + "\n".join(lines[1:42]) + "\n")
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:" in err and "too short" in err


_SMALL = clip_path("09_01").read_text()[:6000]  # hierarchy and a few frames: fast to mangle
_SEED_TEXT = GOOD


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    ops=st.lists(st.sampled_from(["delete", "insert", "replace_token", "duplicate_line", "drop_line"]), min_size=1,
                 max_size=4),
)
def test_mangled_bvh_raises_only_bvherror(data, ops):
    text = data.draw(st.sampled_from([_SEED_TEXT, _SMALL.rsplit("\n", 3)[0]]))
    for op in ops:
        if not text:
            break
        i = data.draw(st.integers(0, len(text) - 1))
        if op == "delete":
            j = data.draw(st.integers(i, min(len(text), i + 40)))
            text = text[:i] + text[j:]
        elif op == "insert":
            s = data.draw(st.text(alphabet=st.sampled_from(list("0123456789.-+eE {}\t\n\rnaNinfxyzJOINTEnd Site")), max_size=12))
            text = text[:i] + s + text[i:]
        elif op == "replace_token":
            toks = text.split(" ")
            k = data.draw(st.integers(0, len(toks) - 1))
            toks[k] = data.draw(st.sampled_from(["nan", "inf", "1e400", "x", "", "CHANNELS", "{", "}", "-0", "7"]))
            text = " ".join(toks)
        else:
            lines = text.split("\n")
            k = data.draw(st.integers(0, len(lines) - 1))
            lines = lines[:k] + ([lines[k]] * 2 if op == "duplicate_line" else []) + lines[k + 1:]
            text = "\n".join(lines)
    try:
        parse_bvh(text, "m.bvh")
    except BVHError as exc:
        assert exc.file == "m.bvh" and exc.line is not None and exc.line >= 1
        assert "\n" not in str(exc)


def test_errors_share_one_tree():
    assert issubclass(BVHError, CadgenError)
