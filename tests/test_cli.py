"""The cadgen command: help, the analyze table, --json and --plot."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest
from conftest import CLIP_NAMES, clip_path

from cadgen.cli import main


def test_help_explains_itself(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "analyze" in out and "BVH" in out
    assert main(["analyze", "--help"]) == 0
    out = capsys.readouterr().out
    for word in ("--plot", "--json", "--frames", "--fixed-threshold", "planarity"):
        assert word in out


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2


@pytest.mark.parametrize("name", CLIP_NAMES)
def test_analyze_table(name, capsys):
    assert main(["analyze", str(clip_path(name))]) == 0
    out = capsys.readouterr().out
    for chain in ("left_arm", "right_arm", "left_leg", "right_leg"):
        assert chain in out
    assert "cycle" in out and "Mp" in out


def test_analyze_json_document(capsys):
    assert main(["analyze", str(clip_path("07_01")), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("clip", "frames", "frame_time", "cycle", "mp", "chains"):
        assert key in doc
    assert set(doc["cycle"]) >= {"start", "end", "period_s"}
    assert doc["frames"] == 317
    assert [c["name"] for c in doc["chains"]] == ["left_arm", "right_arm", "left_leg", "right_leg"]
    for c in doc["chains"]:
        assert c["plane"] in ("sagittal", "coronal", "transverse")
        assert isinstance(c["mp"], float)
        assert len(c["bones"]) == 2
        for b in c["bones"]:
            assert set(b) >= {"name", "range_deg", "fixed"}
    assert 1.0 < doc["cycle"]["period_s"] < 1.15


def test_analyze_plot(tmp_path, capsys):
    png = tmp_path / "sub" / "angles.png"
    assert main(["analyze", str(clip_path("09_01")), "--plot", str(png), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["plot"] == str(png)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_frames_option_and_bad_value(capsys):
    assert main(["analyze", str(clip_path("07_01")), "--frames", "20:150", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cycle"]["start"] == 20 and doc["cycle"]["end"] == 150 and doc["cycle"]["source"] == "design"
    assert main(["analyze", str(clip_path("07_01")), "--frames", "150:20"]) == 2
    assert "motion.frames" in capsys.readouterr().err
    assert main(["analyze", str(clip_path("07_01")), "--frames", "x"]) == 2


def test_console_script_installed():
    exe = shutil.which("cadgen") or str(__import__("pathlib").Path(sys.executable).with_name("cadgen"))
    out = subprocess.run([exe, "analyze", str(clip_path("002_01"))], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "CC_Base_L_Thigh" in out.stdout


def test_solve_json_and_plots(tmp_path, capsys):
    design = clip_path("09_01").parent.parent / "runner" / "design.json"
    assert main(["solve", str(design), "--json", "--plot", str(tmp_path), "--quiet"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["name"] == "runner" and doc["status"] == "ok"
    assert [c["name"] for c in doc["chains"]] == ["left_arm", "right_arm", "left_leg", "right_leg"]
    for c in doc["chains"]:
        for b in c["bones"]:
            assert set(b) >= {"name", "range_deg", "rms_deg", "max_deg", "fixed"}
            assert b["fixed"] or b["module"]["turns"] in (-3, -2, -1, 1, 2, 3)
            assert 0.0 <= b["outside_h1"] <= 1.0
    # The run's shins flex twice per stride: about a third of their variance is outside harmonic 1, and they
    # are the bones one four-bar replays worst.
    legs = {(c["name"], b["name"]): b for c in doc["chains"] if c["name"].endswith("leg") for b in c["bones"]}
    for side in ("left_leg", "right_leg"):
        shin, thigh = legs[(side, "shin")], legs[(side, "thigh")]
        assert shin["outside_h1"] > 0.25 > thigh["outside_h1"] and shin["rms_deg"] > thigh["rms_deg"]
    assert set(doc["timings"]) >= {"read_s", "analysis_s", "fit_s", "plot_s"}
    assert len(doc["plots"]) == 4
    for p in doc["plots"]:
        data = open(p, "rb").read()
        assert data[:4] == b"\x89PNG" and len(data) > 20_000


def test_solve_table_and_progress(capsys):
    design = clip_path("07_01").parent.parent / "walker" / "design.json"
    assert main(["solve", str(design)]) == 0
    cap = capsys.readouterr()
    assert "RMS" in cap.out and "m_i" in cap.out and "left_leg" in cap.out and "median" in cap.out
    assert "fitted left_arm" in cap.err
