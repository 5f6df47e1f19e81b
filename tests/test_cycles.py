"""Cycle finding on clips that do more than loop: idle starts, walk-in and walk-out, no cycle at all."""

from __future__ import annotations

import json

import pytest
from conftest import clip_path
from variants import bvh_text, idle_start, speed, walk_in_out

from cadgen.cli import main
from solver.analysis import AnalysisStatus, analyze
from solver.bvh import read_bvh


def _analyse(tmp_path, name, variant):
    p = tmp_path / f"{name}.bvh"
    p.write_text(bvh_text(clip_path(name), variant))
    return analyze(read_bvh(p)), read_bvh(p)


@pytest.mark.parametrize("name", ["07_01", "002_01", "09_01", "23_15"])
def test_an_idle_start_is_skipped_and_the_same_cycle_found(tmp_path, name):
    base, clip = _analyse(tmp_path, name, speed(1.0))
    still = 1.5
    a, vclip = _analyse(tmp_path, name, idle_start(still))
    added = vclip.n_frames - clip.n_frames
    assert a.status is AnalysisStatus.OK
    assert abs(a.cycle.period_frames - base.cycle.period_frames) <= 2
    lo, hi = a.cycle.searched
    assert added - 0.25 / clip.frame_time <= lo <= added + 1  # the still frames are not searched (a pad left)
    assert a.cycle.start >= lo and a.cycle.closure_deg < base.cycle.closure_deg + 1.0
    assert any("are still" in w for w in a.warnings)
    # and the bones move about as in the clip itself (where it holds two whole cycles: the run's 1.7 offer
    # windows a quarter cycle apart whose ranges differ by up to 8 deg)
    if clip.n_frames < 2 * base.cycle.period_frames:
        return
    for cb, ca in zip(base.chains, a.chains):
        for bb, ba in zip(cb.bones, ca.bones):
            assert ba.range_deg == pytest.approx(bb.range_deg, abs=6.0), (cb.name, bb.name)


def test_the_shipped_clips_keep_their_cycles(tmp_path):
    # Found by the whole-clip search before the still stretches were cut off (d979b12).
    want = {"07_01": (60, 190), "002_01": (52, 118), "09_01": (1, 90), "23_15": (115, 268)}
    for name, (start, end) in want.items():
        a = analyze(read_bvh(clip_path(name)))
        assert (a.cycle.start, a.cycle.end) == (start, end), name
        assert not any("are still" in w for w in a.warnings)


def test_a_walk_in_and_out_takes_a_full_amplitude_cycle(tmp_path):
    base, clip = _analyse(tmp_path, "23_15", speed(1.0))
    fade = 0.4
    a, vclip = _analyse(tmp_path, "23_15", walk_in_out(fade))
    assert a.status is AnalysisStatus.OK
    head = int(round(0.5 / clip.frame_time)) + 1  # the still half second, then the fade
    fade_f = int(round(fade / clip.frame_time))
    assert a.cycle.start >= head + fade_f - 2 and a.cycle.end <= vclip.n_frames - head - fade_f + 2
    arms = [b.range_deg for c in a.chains if c.name.endswith("arm") for b in c.bones[:1]]
    base_arms = [b.range_deg for c in base.chains if c.name.endswith("arm") for b in c.bones[:1]]
    assert min(arms) > 0.9 * min(base_arms)


def test_a_clip_without_a_cycle_is_refused_in_one_line(tmp_path, capsys):
    clip = tmp_path / "dance.bvh"
    clip.write_text(clip_path("005_03").read_text())
    d = tmp_path / "design.json"
    d.write_text(json.dumps({"name": "dance", "motion": {"bvh": "dance.bvh"}}))
    assert main(["solve", str(d), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no repeating motion cycle" in err and "motion.frames" in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "mechanism.json").exists()
    # analyze still reports it, with finite numbers only
    assert main(["analyze", str(clip), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] == "not_periodic" and doc["cycle"]["searched"] is None
