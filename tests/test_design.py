"""design.json: the minimal file works, every bad file gives a field path, a line and exit code 2."""

from __future__ import annotations

import json

import jsonschema
import pytest
from conftest import CLIPS, ROOT

from cadgen.cli import main
from cadgen.design import load_design, schema
from cadgen_base.errors import DesignError


def _write(tmp_path, text: str):
    (tmp_path / "clips").mkdir(exist_ok=True)
    clip = tmp_path / "clips" / "07_01.bvh"
    if not clip.exists():
        clip.write_bytes((CLIPS / "07_01.bvh").read_bytes())
    p = tmp_path / "design.json"
    p.write_text(text)
    return p


def test_schema_is_valid_and_examples_match():
    jsonschema.Draft202012Validator.check_schema(schema())
    for d in sorted(CLIPS.parent.glob("*/design.json")):
        design = load_design(d)
        assert design.bvh.is_file()


def test_minimal_design_uses_defaults(tmp_path):
    d = load_design(_write(tmp_path, '{"name": "walker", "motion": {"bvh": "clips/07_01.bvh"}}'))
    assert d.name == "walker" and d.bvh == (tmp_path / "clips" / "07_01.bvh").resolve()
    assert d.analysis.frames is None and d.analysis.fixed_threshold_rad == 0.35
    assert d.fit.repeat_cycles == 10


def test_all_options(tmp_path):
    doc = {
        "name": "w",
        "motion": {"bvh": "clips/07_01.bvh", "frames": [60, 190], "planes": {"left_arm": "coronal"},
                   "limbs": {"left_arm": ["LeftArm", "LeftForeArm", "LeftHand"]}, "fixed_threshold_rad": 0.2,
                   "skip_reference": False},
        "fit": {"min_transmission_deg": 25, "max_turns": 2, "seed": 4, "starts": 3, "bar_ratio_weight": 0.0,
                "repeat_cycles": 5},
    }
    d = load_design(_write(tmp_path, json.dumps(doc)))
    assert d.analysis.frames == (60, 190) and d.analysis.planes == {"left_arm": "coronal"}
    assert d.analysis.limbs == {"left_arm": ("LeftArm", "LeftForeArm", "LeftHand")}
    assert d.fit.max_turns == 2 and d.fit.min_transmission_deg == 25


BAD = {
    "not_json": ('{"name": "w",\n "motion": {"bvh": "clips/07_01.bvh",}\n}', 2, None, "not valid JSON"),
    "unknown_key": ('{"name": "w",\n "motion": {"bvh": "clips/07_01.bvh",\n "speed": 3}}', 3, "motion.speed",
                    "unknown key 'speed'"),
    "wrong_type": ('{"name": "w",\n "motion": {"bvh": "clips/07_01.bvh",\n "frames": [1, "x"]}}', 3,
                   "motion.frames[1]", "not of type 'integer'"),
    "missing_bvh": ('{"name": "w", "motion": {}}', 1, "motion", "missing required key 'bvh'"),
    "missing_clip": ('{"name": "w",\n "motion": {"bvh": "clips/nope.bvh"}}', 2, "motion.bvh", "clip not found"),
    "reversed_frames": ('{"name": "w",\n "motion": {"bvh": "clips/07_01.bvh",\n "frames": [80, 40]}}', 3,
                        "motion.frames", "end 40 is before start 80"),
    "bad_plane": ('{"name": "w", "motion": {"bvh": "clips/07_01.bvh", "planes": {"left_arm": "diagonal"}}}', 1,
                  "motion.planes.left_arm", "diagonal"),
    "bad_name": ('{"name": "a/b", "motion": {"bvh": "clips/07_01.bvh"}}', 1, "name", "does not match"),
    "thin_strut": ('{"name": "w", "motion": {"bvh": "clips/07_01.bvh"},\n "fabrication": {"strut_mm": 5}}', 2,
                   "fabrication.strut_mm", "less than the minimum of 20"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_designs(case, tmp_path, capsys):
    text, line, field, fragment = BAD[case]
    p = _write(tmp_path, text)
    with pytest.raises(DesignError) as info:
        load_design(p)
    assert info.value.line == line and info.value.field == field, str(info.value)
    assert fragment in str(info.value)
    assert main(["solve", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and str(p) in err


def test_frames_beyond_the_clip(tmp_path, capsys):
    p = _write(tmp_path, '{"name": "w", "motion": {"bvh": "clips/07_01.bvh", "frames": [100, 400]}}')
    assert main(["solve", str(p), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "motion.frames: end 400 is beyond the clip's last frame 316" in err


def test_missing_design_file(tmp_path, capsys):
    assert main(["solve", str(tmp_path / "none.json")]) == 2
    assert "cannot read the design file" in capsys.readouterr().err


def test_published_schemas_are_valid_and_accept_a_solved_mechanism():
    import jsonschema

    from cadgen.design import schema as design_schema
    from cadgen.mechfile import load_mechanism, schema as mechanism_schema

    for s in (design_schema(), mechanism_schema()):
        jsonschema.Draft202012Validator.check_schema(s)
    mech = load_mechanism(ROOT / "tests" / "data" / "mechanisms" / "walker.json")
    assert mech.name == "walker" and len(mech.parts) > 100


@pytest.mark.parametrize("edit,fragment", [
    (lambda m: m["parts"][0].update(axle="nowhere"), "is not an axle part"),
    (lambda m: m["joints"][0].update(child="ghost"), "neither a part"),
    (lambda m: next(j for j in m["joints"] if j["kind"] == "fourbar")["bars_mm"].__setitem__(3, 1.0),
     "cannot be assembled"),
    (lambda m: m["parts"][5].update(teeth=14.0) if "teeth" in m["parts"][5] else
     next(p for p in m["parts"] if "teeth" in p).update(teeth=14.0), "not of type 'integer'"),
    (lambda m: m.update(name="../../x"), "not a valid name"),
    (lambda m: m["parts"].append(dict(m["parts"][0])), "used twice"),
])
def test_mechanism_defects_are_named(edit, fragment):
    """Each planted defect in a real mechanism is refused by the gate, naming it."""
    import json

    from cadgen.mechfile import validate_mechanism
    from cadgen_base.errors import MechanismError

    mech = json.loads((ROOT / "tests" / "data" / "mechanisms" / "walker.json").read_text())
    edit(mech)
    with pytest.raises(MechanismError, match=fragment):
        validate_mechanism(mech, "m.json")
