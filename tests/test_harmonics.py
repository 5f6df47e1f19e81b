"""Per-joint harmonic analysis: spectrum shares, the one-four-bar floor, and what `cadgen analyze` shows."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import clip_path
from solver.analysis import analyze
from solver.bvh import read_bvh
from solver.harmonics import HarmonicStatus, best_fourbar, harmonic_analysis, spectrum_shares
from solver.motion import _Module, _simulate

N = 120
T = np.arange(N + 1) / N


def test_shares_are_the_variance_in_each_harmonic():
    y = 0.4 + 0.3 * np.sin(2 * np.pi * T) + 0.2 * np.cos(4 * np.pi * T + 0.3) + 0.1 * np.sin(10 * np.pi * T)
    h1, h2, h3, rest = spectrum_shares(y)
    total = 0.3 ** 2 + 0.2 ** 2 + 0.1 ** 2
    assert h1 == pytest.approx(0.09 / total, abs=1e-9)
    assert h2 == pytest.approx(0.04 / total, abs=1e-9)
    assert h3 == pytest.approx(0.0, abs=1e-9)
    assert rest == pytest.approx(0.01 / total, abs=1e-9)
    assert spectrum_shares(np.full(N + 1, 0.2)) == (0.0, 0.0, 0.0, 0.0)


def test_a_four_bar_motion_is_replayed_and_a_double_flex_is_not():
    truth = _simulate([_Module(np.array([0.35, 0.85, 1.05, 0.9, 0.3]), 1, 1.0)], T)[0]
    rms, turns = best_fourbar(truth)
    assert rms < 0.5 and turns == 1
    # Half harmonic 1, half harmonic 2 (a knee flexing twice per stride): at 2 turns a four-bar has no
    # harmonic 1 at all, and at 1 turn its quick return gives only a little of harmonic 2 (measured: it
    # leaves 47 % of the angle's RMS).
    double = 0.35 * np.sin(2 * np.pi * T) + 0.35 * np.sin(4 * np.pi * T + 1.0)
    rms2, turns2 = best_fourbar(double)
    sd = math.degrees(float(np.std(double[:-1])))
    assert rms2 >= 0.35 * sd and abs(turns2) == 1


def test_the_speeds_skipped_by_their_floor_would_not_have_won():
    """The floor (variance outside a speed's harmonics) only skips fits that could not have been best."""
    a = analyze(read_bvh(clip_path("23_15")))
    shin = a.chain("left_leg").bones[1].angles
    pruned = best_fourbar(shin)
    every = min((best_fourbar(shin, speeds=(m,)) for m in (1, -1, 2, -2)), key=lambda r: r[0])
    assert pruned[0] == pytest.approx(every[0], abs=1e-9)


def test_walker_shins_need_more_than_one_four_bar():
    h = harmonic_analysis(analyze(read_bvh(clip_path("07_01"))))
    assert h.status is HarmonicStatus.NEEDS_MORE
    by = {(j.limb, j.bone): j for j in h.joints}
    for limb in ("left_leg", "right_leg"):
        shin, thigh = by[(limb, "shin")], by[(limb, "thigh")]
        assert 0.3 <= 1.0 - shin.shares[0] <= 0.7  # the project's own figure: 31-64% in harmonics >= 2
        assert shin.needs_more and not thigh.needs_more
        assert shin.fourbar_rms_deg > thigh.fourbar_rms_deg
    for j in h.joints:
        assert sum(j.shares) == pytest.approx(1.0, abs=1e-9)
        # A four-bar at one turn holds harmonics 1, 2, 3 ... together: never much worse than a sinusoid here.
        assert j.fourbar_rms_deg <= j.sinusoid_rms_deg + 0.5


def test_analyze_prints_and_serialises_the_harmonics(capsys):
    from cadgen.cli import main

    assert main(["analyze", str(clip_path("07_01")), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    joints = doc["harmonics"]["joints"]
    assert len(joints) == 8 and doc["harmonics"]["status"] == "needs_more"
    assert {(j["limb"], j["bone"]) for j in joints if j["needs_more"]} == {("left_leg", "shin"),
                                                                           ("right_leg", "shin")}
    assert main(["analyze", str(clip_path("07_01"))]) == 0
    text = capsys.readouterr().out
    assert "needs more" in text and "four-bar" in text
