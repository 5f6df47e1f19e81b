"""Fuzzing the whole command line with generated hostile input (hypothesis, seeded).

Families: mangled BVH clips (real CMU data, cut, spliced and with extreme values), BVH hierarchies
nested thousands deep, design.json files (types, extremes, non-finite and huge numbers, deep nesting,
hostile names and paths) and mechanism.json files (a real solved walker, mutated). For every case:

* exit 0 (or 1 for a result that fails a check) or exit 2 with exactly one line ``cadgen: error: ...``;
  never a traceback, never exit 3 (a bug);
* JSON output, when printed, is strict JSON (no NaN or Infinity);
* nothing is written outside the case's own folder, and nothing already there is deleted or changed.

Every generator is seeded (``derandomize``), so a failure repeats.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
from pathlib import Path

import pytest
from conftest import ROOT, clip_path, synthetic_walker
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cadgen.cli import main
from cadgen.mechfile import validate_mechanism
from cadgen_base.errors import MechanismError
from solver.mechanism import Mechanism

FUZZ = settings(deadline=None, derandomize=True, suppress_health_check=list(HealthCheck), database=None)
COUNTS: dict[str, list[int]] = {}  # family -> [cases, clean errors, successes]


def _strict(text: str):  # noqa: ANN202
    def bad(c: str):  # noqa: ANN202
        raise AssertionError(f"non-finite JSON output: {c}")

    return json.loads(text, parse_constant=bad)


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for p in folder.rglob("*"):
        if p.is_file() and not p.is_symlink():
            st_ = p.stat()
            out[str(p.relative_to(folder))] = (st_.st_size, st_.st_mtime_ns)
    return out


def run_cli(args: list[str], family: str, sandbox: Path) -> tuple[int, str, str]:
    """Run the CLI in-process in ``sandbox``; assert the contract; return code, stdout, stderr."""
    keep = sandbox / "keep"
    keep.mkdir(exist_ok=True)
    (keep / "user.txt").write_text("the user's own file")
    before_root = _snapshot(ROOT / "examples")
    before_keep = _snapshot(keep)
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(sandbox)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(args)
    finally:
        os.chdir(cwd)
    o, e = out.getvalue(), err.getvalue()
    counts = COUNTS.setdefault(family, [0, 0, 0])
    counts[0] += 1
    assert "Traceback" not in e and "Traceback" not in o
    assert rc in (0, 1, 2), f"exit {rc}: {e.strip()[:500]}"
    if rc == 2:
        counts[1] += 1
        lines = e.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cadgen: error: "), e[:500]
    else:
        counts[2] += 1
    if "--json" in args and rc in (0, 1):
        _strict(o)
    assert _snapshot(keep) == before_keep
    assert _snapshot(ROOT / "examples") == before_root
    return rc, o, e


# ---------------------------------------------------------------- BVH

_WALK = clip_path("09_01").read_text().replace("\r\n", "\n")
_HEAD, _MOTION = _WALK.split("MOTION\n")
_ROWS = _MOTION.splitlines()[2:]
_SYN = synthetic_walker(fps=30.0, cycles=3.0)


def _clip(rows: list[str], frame_time: str = "0.008333", head: str = _HEAD) -> str:
    return head + f"MOTION\nFrames: {len(rows)}\nFrame Time: {frame_time}\n" + "\n".join(rows) + "\n"


_EXTREME = ["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "5e-324", "0", "-0", "1" * 5000, "x", "",
            "0x10", "1_000", "\x00", "１"]


@st.composite
def mangled_bvh(draw) -> str:  # noqa: ANN001
    kind = draw(st.sampled_from(["rows", "token", "frame_time", "offset", "frames", "splice", "bytes", "still",
                                 "channels", "synthetic"]))
    rows = _ROWS[: draw(st.integers(1, len(_ROWS)))]
    if kind == "rows":
        return _clip(rows)
    if kind == "token":
        k = draw(st.integers(0, len(rows) - 1))
        toks = rows[k].split()
        toks[draw(st.integers(0, len(toks) - 1))] = draw(st.sampled_from(_EXTREME))
        return _clip(rows[:k] + [" ".join(toks)] + rows[k + 1:])
    if kind == "frame_time":
        return _clip(rows, draw(st.sampled_from(_EXTREME + ["1e-7", "100", "0.0000001", "-0.01"])))
    if kind == "offset":
        val = draw(st.sampled_from(_EXTREME))
        return _clip(rows, head=_HEAD.replace("OFFSET 0", f"OFFSET {val}", draw(st.integers(1, 3))))
    if kind == "frames":
        text = _clip(rows)
        return text.replace(f"Frames: {len(rows)}", f"Frames: {draw(st.sampled_from(_EXTREME + ['-5', '99999']))}")
    if kind == "splice":
        text = _clip(rows)
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 200)))
        return text[:i] + draw(st.sampled_from(["", "{", "}", "JOINT", "End Site", "MOTION\n", "\r", "\x00"])) + text[j:]
    if kind == "bytes":
        text = _clip(rows)
        i = draw(st.integers(0, len(text)))
        return text[:i] + draw(st.text(max_size=20)) + text[i:]
    if kind == "still":  # every frame the same pose: no motion at all
        return _clip([rows[0]] * draw(st.integers(1, 400)))
    if kind == "channels":
        n = draw(st.sampled_from(["7", "-1", "99999999999999999999", "3.0", "x"]))
        return _clip(rows).replace("CHANNELS 3", f"CHANNELS {n}", 1)
    lines = _SYN.splitlines()
    k = draw(st.integers(0, len(lines) - 1))
    return "\n".join(lines[:k] + [draw(st.sampled_from(_EXTREME))] + lines[k + 1:])


@settings(FUZZ, max_examples=100)
@given(text=mangled_bvh(), as_json=st.booleans())
def test_fuzz_bvh_analyze(text, as_json, tmp_path_factory):
    sandbox = tmp_path_factory.mktemp("bvh")
    p = sandbox / "clip.bvh"
    p.write_text(text, errors="surrogatepass")
    run_cli(["analyze", str(p)] + (["--json"] if as_json else []), "bvh", sandbox)


@settings(FUZZ, max_examples=12)
@given(depth=st.sampled_from([100, 999, 1000, 5000, 20000]), shape=st.sampled_from(["chain", "braces", "endsites"]))
def test_fuzz_deep_hierarchy(depth, shape, tmp_path_factory):
    sandbox = tmp_path_factory.mktemp("deep")
    if shape == "chain":
        body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" for k in range(depth)) + "}\n" * depth
        n = depth
    elif shape == "braces":
        body, n = "{\n" * depth + "}\n" * depth, 0
    else:
        body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n"
                       for k in range(depth)) + "}\n" * depth
        n = depth
    text = ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n" + body + "}\nMOTION\nFrames: 2\n"
            "Frame Time: 0.01\n" + (" ".join(["0"] * (n + 1)) + "\n") * 2)
    p = sandbox / "deep.bvh"
    p.write_text(text)
    run_cli(["analyze", str(p), "--json"], "deep_bvh", sandbox)


def test_fuzz_special_files(tmp_path):
    fifo = tmp_path / "fifo.bvh"
    os.mkfifo(fifo)
    for path in ("/dev/zero", "/dev/null", "/proc/self/environ", "/etc/passwd", str(fifo), str(tmp_path),
                 "/nonexistent/x.bvh", "a\x00b.bvh", "x" * 5000):
        for cmd in (["analyze", path], ["build", path, "--quiet"], ["solve", path, "--quiet"],
                    ["check", path, "--quiet"]):
            rc, _, err = run_cli(cmd, "special_files", tmp_path)
            assert rc == 2
            assert "PATH=" not in err and "root:x:" not in err and "HOME=" not in err


# ---------------------------------------------------------------- design.json

_DESIGN_VALUES = st.one_of(
    st.sampled_from([0, -1, 1, 2, 60.0, 1e-300, 1e300, 2**63, 10**25, True, None, "", "x" * 300, [], {}, [1] * 5,
                     0.5, 6.3, 400, 7.5]),
    st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=8))
_FIELDS = [("motion", "fixed_threshold_rad"), ("motion", "frames"), ("motion", "skip_reference"), ("motion", "bvh"),
           ("fit", "bar_ratio_weight"), ("fit", "min_transmission_deg"), ("fit", "max_turns"), ("fit", "repeat_cycles"),
           ("fit", "starts"), ("fit", "seed"), ("layout", "gear_module_mm"), ("layout", "min_teeth"),
           ("layout", "max_teeth"), ("layout", "min_bar_mm"), ("layout", "max_slack_teeth"),
           ("layout", "time_limit_s"), ("layout", "max_scale_mm"), ("layout", "catalog"), ("layout", "weights"),
           ("fabrication", "kerf_mm"), ("fabrication", "bar_width_mm"), ("fabrication", "pin_diameter_mm"),
           ("fabrication", "sheet"), ("fabrication", "catalog"), ("fabrication", "backlash_mm"), ("x", "y")]
_RAW = ["NaN", "Infinity", "-Infinity", "1e400", "-1e400", "1" * 5000, "[" * 2000 + "]" * 2000, "{}", "\"\\u0000\""]
_NAMES = ["walker\n", "../../somewhere", "/abs", "a/b", "..", ".", "", "w" * 65, "ok.name", "naïve", "a b", "w\x00"]


@st.composite
def design_text(draw) -> str:  # noqa: ANN001
    doc = {"name": "fz", "motion": {"bvh": str(clip_path("07_01"))}}
    kind = draw(st.sampled_from(["field", "raw", "name", "path", "structure"]))
    if kind == "field":
        for _ in range(draw(st.integers(1, 3))):
            sec, key = draw(st.sampled_from(_FIELDS))
            doc.setdefault(sec, {})[key] = draw(_DESIGN_VALUES)
        return json.dumps(doc)
    if kind == "raw":
        sec, key = draw(st.sampled_from(_FIELDS))
        doc.setdefault(sec, {})[key] = "@@"
        return json.dumps(doc).replace('"@@"', draw(st.sampled_from(_RAW)))
    if kind == "name":
        doc["name"] = draw(st.sampled_from(_NAMES))
        return json.dumps(doc)
    if kind == "path":
        doc["motion"]["bvh"] = draw(st.sampled_from(["/proc/self/environ", "/dev/zero", "/etc/passwd", "/", "",
                                                     "missing.bvh", "x" * 5000, "a\x00b"]))
        return json.dumps(doc)
    return draw(st.sampled_from(["", "[]", "null", "1", "{", "\"s\"", json.dumps({"motion": {"limbs": {"left_arm": [1] * 100000}}, "name": "a"}),
                                 json.dumps({"name": "a", "motion": {"bvh": "x", "limbs": {"left_arm": ["a", "b", "c"] * 2}}})]))


@settings(FUZZ, max_examples=300)
@given(text=design_text())
def test_fuzz_design_validation(text, tmp_path_factory):
    """Every design goes through load_design: a Design or one DesignError, fast (the fit is not run)."""
    from cadgen.design import load_design
    from cadgen_base.errors import CadgenError

    sandbox = tmp_path_factory.mktemp("design")
    p = sandbox / "design.json"
    p.write_text(text, errors="surrogatepass")
    counts = COUNTS.setdefault("design_validation", [0, 0, 0])
    counts[0] += 1
    try:
        load_design(p)
        counts[2] += 1
    except CadgenError as exc:
        counts[1] += 1
        assert "\n" not in str(exc) and len(str(exc)) < 1200


# Extreme but valid settings. End to end through the command line for the stages before the layout (and the
# layout's time limit, whose diagnosis once recursed); the layout's own extremes on one shared fit.
_EXTREME_RUNS = [
    {"layout": {"time_limit_s": 1e-9}},
    {"fit": {"starts": 1, "repeat_cycles": 1, "max_turns": 1, "min_transmission_deg": 80}},
    {"motion": {"fixed_threshold_rad": 6.3}},
    # (the joint optimisation off: on this clip it scans three floors, 50 s, and is tested elsewhere)
    {"motion": {"frames": [0, 8]}, "fit": {"codesign": "off"}},
]
_EXTREME_LAYOUTS = [
    {"min_bar_mm": 500}, {"max_scale_mm": 1e-3}, {"max_belt_center_mm": 1e-3, "belt_window_mm": 1e-3},
    {"min_teeth": 200, "max_teeth": 200}, {"weights": (0.0, 0.0, 0.0, 0.0)}, {"max_slack_teeth": 0.0},
    {"gear_module_mm": 5.0}, {"pulley_clearance_mm": 100.0}, {"min_teeth": 6, "max_teeth": 6},
]


@pytest.mark.parametrize("extra", _EXTREME_RUNS, ids=[json.dumps(e)[:40] for e in _EXTREME_RUNS])
def test_fuzz_extreme_settings_solve(extra, tmp_path):
    clip = tmp_path / "walk.bvh"
    clip.write_text(_SYN)
    doc = {"name": "ext", "motion": {"bvh": str(clip)}}
    for sec, vals in extra.items():
        doc.setdefault(sec, {}).update(vals)
    d = tmp_path / "design.json"
    d.write_text(json.dumps(doc))
    run_cli(["solve", str(d), "--json", "--quiet", "--out", str(tmp_path / "out")], "design_solve", tmp_path)


@pytest.fixture(scope="module")
def short_fit(tmp_path_factory):
    from cadgen.api import solve

    clip = tmp_path_factory.mktemp("syn") / "walk.bvh"
    clip.write_text(_SYN)
    d = clip.parent / "design.json"
    d.write_text(json.dumps({"name": "ext", "motion": {"bvh": str(clip)}}))
    return solve(d, layout=False)


@pytest.mark.parametrize("lay", _EXTREME_LAYOUTS, ids=[json.dumps(e)[:40] for e in _EXTREME_LAYOUTS])
def test_fuzz_extreme_layout_settings(lay, short_fit):
    """The layout and the mechanism with extreme settings: a mechanism or one clean CadgenError."""
    from cadgen_base.errors import CadgenError
    from solver.layout import LayoutSettings, solve_layout
    from solver.mechanism import build_mechanism, final_fidelity
    from cadgen_base.jsonsafe import dumps

    counts = COUNTS.setdefault("layout_extremes", [0, 0, 0])
    counts[0] += 1
    settings = LayoutSettings(**lay)
    try:
        layout = solve_layout(short_fit.analysis, short_fit.fit, settings)
        mech = build_mechanism("ext", short_fit.analysis, short_fit.fit, layout, settings)
        final_fidelity(mech, short_fit.fit)
        validate_mechanism(json.loads(dumps(mech.to_json())), "solved")  # what solve writes, build accepts
        counts[2] += 1
    except CadgenError as exc:
        counts[1] += 1
        assert "\n" not in str(exc)


# ---------------------------------------------------------------- mechanism.json

_MECH = json.loads((ROOT / "tests" / "data" / "mechanisms" / "walker.json").read_text())
_MECH_VALUES = [None, 0, -1, 1e-9, 1e5, 1e9, -1e9, 60.0, 2.5, True, "", "x", "../x", [], {}, [0, 0], [1, 2, 3],
                "left_arm/m1/D", "crank/shaft", "body", 7, 401, 10**30]


def _paths(doc, prefix=()):  # noqa: ANN001, ANN202
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


_MECH_PATHS = list(_paths(_MECH))


@st.composite
def mechanism_doc(draw):  # noqa: ANN001, ANN202
    doc = json.loads(json.dumps(_MECH))
    rng = random.Random(draw(st.integers(0, 2**32 - 1)))
    for _ in range(draw(st.integers(1, 3))):
        path = _MECH_PATHS[rng.randrange(len(_MECH_PATHS))]
        node = doc
        try:
            for k in path[:-1]:
                node = node[k]
            last = path[-1]
            op = draw(st.sampled_from(["set", "delete", "scale", "swap_id"]))
            if op == "delete":
                del node[last]
            elif op == "scale" and isinstance(node[last], (int, float)) and not isinstance(node[last], bool):
                node[last] = node[last] * draw(st.sampled_from([0, -1, 2, 10, 0.01, 1e6]))
            elif op == "swap_id":
                other = _MECH["parts"][rng.randrange(len(_MECH["parts"]))]["id"]
                node[last] = other
            else:
                node[last] = draw(st.sampled_from(_MECH_VALUES))
        except (KeyError, IndexError, TypeError):
            continue
    return doc


@settings(FUZZ, max_examples=100)
@given(doc=mechanism_doc())
def test_fuzz_mechanism_validation(doc):
    """A mutated mechanism is either valid or refused with one MechanismError (schema, references, kinematics)."""
    counts = COUNTS.setdefault("mechanism_validation", [0, 0, 0])
    counts[0] += 1
    try:
        validate_mechanism(doc, "m.json")
        counts[2] += 1
    except MechanismError as exc:
        counts[1] += 1
        assert "\n" not in str(exc)


# A number of the walker's file made NaN or out of range (the text must be there, or the file stays valid).
_MECH_TEXT = json.dumps(_MECH)
_MODULE = f'"gear_module_mm": {json.dumps(_MECH["gear_module_mm"])}'
assert _MODULE in _MECH_TEXT


@settings(FUZZ, max_examples=11)
@given(raw=st.sampled_from(["", "{", "[]", "NaN", _MECH_TEXT.replace(_MODULE, '"gear_module_mm": NaN', 1),
                            _MECH_TEXT.replace(_MODULE, '"gear_module_mm": 1e400', 1), "[" * 3000 + "]" * 3000,
                            json.dumps(_MECH)[:5000], json.dumps({**_MECH, "name": "../../escape"}),
                            json.dumps({**_MECH, "name": "walker\n"}), json.dumps({**_MECH, "version": 2})]))
def test_fuzz_mechanism_files_cli(raw, tmp_path_factory):
    sandbox = tmp_path_factory.mktemp("mech")
    p = sandbox / "mechanism.json"
    p.write_text(raw)
    rc, _, _ = run_cli(["build", str(p), "--quiet", "--check-samples", "0"], "mechanism_cli", sandbox)
    assert rc == 2
    assert not (sandbox.parent.parent / "escape").exists()



def _edited() -> Mechanism:
    """The walker's mechanism edited by hand three ways, each still valid: a gear that no longer matches its
    mate's centre distance (its mesh's ratio edited with it, as validation asks), a crank bar 5% longer (the
    four-bar still closes), an axle moved 3 mm."""
    doc = json.loads(json.dumps(_MECH))
    parts = {p["id"]: p for p in doc["parts"]}
    parts["left_leg/m1/D"]["teeth"] += 3
    mesh = next(j for j in doc["joints"] if j["kind"] == "mesh" and j["parent"] == "left_leg/m1/D")
    mesh["ratio"] = -parts["left_leg/m1/D"]["teeth"] / parts[mesh["child"]]["teeth"]
    j = next(j for j in doc["joints"] if j["kind"] == "fourbar" and j["parent"] == "right_arm/m1/B")
    j["bars_mm"][0] *= 1.05
    parts["right_arm/m1/B"]["length_mm"] = j["bars_mm"][0]
    parts["left_arm/m2/A"]["position_mm"][0] += 3.0
    return validate_mechanism(doc, "edited")  # valid: the gate lets it through to the build


def test_fuzz_edited_mechanism_builds_or_fails_cleanly(tmp_path):
    """A hand-edited mechanism that passes validation goes through the whole build: a result or one clean line."""
    p = tmp_path / "mechanism.json"
    p.write_text(_edited().dumps())
    run_cli(["build", str(p), "--quiet", "--check-samples", "12", "--out", str(tmp_path / "out")], "mechanism_build",
            tmp_path)


def test_fuzz_counts_report(capsys):
    """Prints the cases per family (for the issue note); runs last in this module."""
    with capsys.disabled():
        for fam, (n, errors, ok) in sorted(COUNTS.items()):
            print(f"\nfuzz {fam}: {n} cases, {errors} clean errors, {ok} ran through, 0 tracebacks")
