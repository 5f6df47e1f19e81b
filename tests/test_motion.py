"""Fitting oscillation modules: recovery of known mechanisms, chaining, fixed bones, real clips."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import clip_path

from solver.analysis import BoneAngles, ChainAnalysis, analyze
from solver.bvh import read_bvh
from cadgen_base.errors import AnalysisError
from solver.fourbar import output_angle
from solver.motion import FitSettings, FitStatus, _Module, _simulate, fit_chain, fit_motion

N = 120
T = np.arange(N + 1) / N


def _chain(angles: list[np.ndarray], fixed: list[bool] | None = None) -> ChainAnalysis:
    fixed = fixed or [False] * len(angles)
    bones = tuple(
        BoneAngles(name, f"J{k}", 1.0, a, float(np.ptp(a)), fx, 1, 1.0)
        for k, (name, a, fx) in enumerate(zip(("thigh", "shin"), angles, fixed))
    )
    return ChainAnalysis("left_leg", ("J0", "J1", "J2"), "names", "sagittal", "snapped", np.array([0, 1.0, 0]), 0.0,
                         0.0, 0.0, 50.0, bones)


def test_eq2_chaining_adds_the_parent_rotation():
    m1 = _Module(np.array([0.3, 0.9, 1.1, 0.4, 0.2]), 1, -1.0)
    m2 = _Module(np.array([0.25, 0.7, 0.95, 1.3, -0.5]), -1, -2.0)
    l1, l2 = _simulate([m1, m2], T)
    phi1 = output_angle(0.4 - 2 * np.pi * T, 0.3, 0.9, 1.0, 1.1, 1)
    np.testing.assert_allclose(l1, phi1 + 0.2, atol=1e-12)
    theta2 = 1.3 - 2 * np.pi * 2 * T + (phi1 - phi1[0])
    np.testing.assert_allclose(l2, output_angle(theta2, 0.25, 0.7, 1.0, 0.95, -1) - 0.5, atol=1e-12)
    # Whole turns: the mechanism closes on itself after one cycle.
    assert abs(np.angle(np.exp(1j * (l2[-1] - l2[0])))) < 1e-9


def test_a_known_mechanism_is_recovered():
    truth = [_Module(np.array([0.35, 0.85, 1.05, 0.9, 0.3]), 1, 1.0),
             _Module(np.array([0.3, 0.8, 1.0, 2.0, -0.4]), 1, 1.0)]
    targets = _simulate(truth, T)
    fit = fit_chain(_chain(targets))
    assert fit.status is FitStatus.OK
    for bone in fit.bones:
        assert bone.rms_deg < 0.5, bone
        assert bone.module is not None and bone.module.turns == 1
        assert bone.module.fourbar.is_crank_rocker()
        assert bone.module.min_transmission_deg >= 20 - 1e-6


def test_fixed_bones_get_no_module_and_do_not_drive_the_child():
    moving = _simulate([_Module(np.array([0.3, 0.8, 1.0, 0.5, 0.0]), 1, 1.0)], T)[0]
    still = np.full(N + 1, 0.2) + 0.01 * np.sin(2 * np.pi * T)
    fit = fit_chain(_chain([still, moving], fixed=[True, False]))
    assert fit.bones[0].module is None and fit.bones[0].fixed
    assert fit.bones[1].module is not None and fit.bones[1].rms_deg < 0.5
    assert fit.bones[1].module.speed_ratio == 1.0  # root module of this limb
    all_fixed = fit_chain(_chain([still, still], fixed=[True, True]))
    assert all_fixed.status is FitStatus.ALL_FIXED and all(b.module is None for b in all_fixed.bones)


def test_fit_is_deterministic():
    a = analyze(read_bvh(clip_path("09_01"))).chain("right_arm")
    f1, f2 = fit_chain(a, FitSettings(seed=3)), fit_chain(a, FitSettings(seed=3))
    for b1, b2 in zip(f1.bones, f2.bones):
        assert b1.module == b2.module
        assert b1.rms_deg == b2.rms_deg


def test_whole_turns_and_reported_errors_match_the_curves():
    a = analyze(read_bvh(clip_path("07_01")))
    fit = fit_motion(a, workers=2)  # the limbs in two processes, as a user's solve fits them on two cores
    here = fit_motion(a, workers=1)  # the same fit in this process
    assert [(c.name, [(b.module, b.rms_deg) for b in c.bones]) for c in fit.chains] == [
        (c.name, [(b.module, b.rms_deg) for b in c.bones]) for c in here.chains]
    assert fit.ok and fit.samples == a.cycle.period_frames
    rms = []
    for chain in fit.chains:
        for bone in chain.bones:
            err = np.angle(np.exp(1j * (bone.target - bone.fitted)))[:-1]
            assert bone.rms_deg == pytest.approx(np.degrees(np.sqrt(np.mean(err**2))), rel=1e-9)
            assert bone.max_deg >= bone.rms_deg
            if bone.module:
                assert isinstance(bone.module.turns, int) and bone.module.turns != 0
                # Phases within one turn: whole turns more put float noise into every pose downstream.
                assert -np.pi <= bone.module.theta0 <= np.pi and -np.pi <= bone.module.beta <= np.pi, bone.module
                rms.append(bone.rms_deg)
    # The goals on a shipped walk: median <= 6 deg, worst <= 12 deg.
    assert np.median(rms) <= 6.0 and max(rms) <= 12.0, rms


def test_no_motion_at_all_is_an_error():
    a = analyze(read_bvh(clip_path("07_01")))
    import dataclasses

    frozen = dataclasses.replace(a, chains=tuple(
        dataclasses.replace(c, bones=tuple(dataclasses.replace(b, fixed=True) for b in c.bones)) for c in a.chains))
    with pytest.raises(AnalysisError, match="no bone moves"):
        fit_motion(frozen)


@pytest.mark.parametrize("speeds", [[-1.0, -2.0], [-1.0, None], [None, None]])
def test_chain_cost_gradient_matches_finite_differences(speeds):
    # The fit gives SLSQP the exact gradient of its cost through the chain (each module's input turns with
    # its parents): it must be the cost of _simulate and its derivative, fixed and free speeds alike.
    from scipy.optimize import approx_fprime

    from solver.motion import _bar_term, _chain_cost, _cost_terms

    t = np.arange(49) / 48
    targets = [0.4 * np.sin(2 * np.pi * t) + 0.1, 0.3 * np.cos(4 * np.pi * t) - 0.2]
    branches = [1, -1]
    z = np.array([0.3, 0.9, 1.1, 0.4, 0.1, 0.25, 1.2, 1.0, 2.0, -0.3] + [-1.2, -1.7][: speeds.count(None)])

    def cost(zz):
        free = iter(zz[10:])
        mods = [_Module(zz[5 * i:5 * i + 5], branches[i], next(free) if speeds[i] is None else speeds[i])
                for i in range(2)]
        return (sum(_cost_terms(tg, o) for tg, o in zip(targets, _simulate(mods, t)))
                + 0.01 * sum(_bar_term(zz[5 * i:5 * i + 3]) for i in range(2)))

    value, grad = _chain_cost(z, branches, speeds, targets, t, 0.01)
    assert value == pytest.approx(cost(z), abs=1e-12)
    assert grad == pytest.approx(approx_fprime(z, cost, 1e-7), abs=1e-5)


def test_the_fit_s_processes_are_one_per_core_or_as_the_variable_says(monkeypatch, capsys, tmp_path):
    import json
    import os

    from cadgen.cli import main
    from cadgen_base.errors import InputError
    from solver.motion import default_workers

    monkeypatch.delenv("CADGEN_FIT_WORKERS", raising=False)
    assert default_workers() == (os.cpu_count() or 1)
    monkeypatch.setenv("CADGEN_FIT_WORKERS", "3")
    assert default_workers() == 3
    for bad in ("0", "-2", "two", "1.5", "\u00b2"):
        monkeypatch.setenv("CADGEN_FIT_WORKERS", bad)
        with pytest.raises(InputError, match="CADGEN_FIT_WORKERS must be a whole number"):
            default_workers()
    design = tmp_path / "design.json"
    design.write_text(json.dumps({"name": "w", "motion": {"bvh": str(clip_path("07_01"))}}))
    assert main(["solve", str(design), "--quiet"]) == 2  # one line, no traceback
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cadgen: error: CADGEN_FIT_WORKERS must be"), err
