"""Team fusion against the per-robot EKF on fixed seeds (the statistical promises of issue 7).

Both teams random-walk on the truth (``benchmarks.estimation``), so every estimator sees the
same trajectories and percepts. Figures measured when the tests were written are in the
comments; the asserted margins leave room around them.
"""

import pytest

from benchmarks import estimation as E

SEEDS, STEPS = [0, 1, 2, 3], 600


@pytest.fixture(scope="module")
def rows():
    scenarios = {"nominal": {}, "mirrored": dict(E.SCENARIOS["mirrored"]), "biased": dict(E.SCENARIOS["biased"])}
    out = E.run_all(["fused", "fused_none"], scenarios, SEEDS, STEPS)
    return {(r["scenario"], r["estimator"]): r for r in out}


@pytest.mark.slow
def test_fused_ball_beats_the_per_robot_ekf(rows):
    fused, ekf = rows["nominal", "fused"], rows["nominal", "ekf"]
    # measured: RMSE 1.07 vs 1.55 m, availability 25.2 vs 11.2 %, ball GOSPA 0.407 vs 0.465 m^2
    assert fused["ball_rmse_m"] < 0.8 * ekf["ball_rmse_m"]
    assert fused["ball_availability"] > 1.8 * ekf["ball_availability"]
    assert fused["ball_gospa_m2"] < 0.95 * ekf["ball_gospa_m2"]
    # other robots: teammates from their own reports (measured GOSPA 2.25 vs 2.99 m^2)
    assert fused["gospa_m2"] < 0.85 * ekf["gospa_m2"]
    # paired over the same seeds, every seed agrees on availability
    assert fused["paired_vs_ekf"]["ball_availability"]["ci95"][0] > 0


@pytest.mark.slow
def test_fused_estimates_are_consistent(rows):
    """No double counting: the self-pose ANEES stays inside its chi-square bounds and the
    ball's median NEES near the chi-square median (1.39 for 2 dof; measured 1.2), neither
    overconfident (as a filter counting its teammates' reports twice would be, above 2)
    nor grossly conservative."""
    fused = rows["nominal", "fused"]
    lo, hi = fused["anees_bounds"]
    assert lo <= fused["self_anees"] <= hi
    assert 0.8 <= fused["ball_nees_median"] <= 2.0


@pytest.mark.slow
def test_mirrored_teammate_is_flagged_and_false_alarms_stay_rare(rows):
    ds, nominal = rows["mirrored", "fused"]["reliability"], rows["nominal", "fused"]["reliability"]
    # measured: half of the observer-seeds flag the mirrored blue_2, after 8.6 s (median of
    # those); false alarms 0.26 % of healthy teammate-seconds on fault-free runs
    assert ds["faulty_agent"] == "blue_2" and ds["detected_share"] >= 0.25
    assert nominal["false_alarm_pct"] < 0.5
    assert rows["mirrored", "fused_none"]["reliability"]["detected_share"] == 0.0


@pytest.mark.slow
def test_biased_teammate_is_flagged_by_half_its_teammates_and_false_alarms_stay_rare(rows):
    """A 1 m biased teammate (blue_2 from 10 s on): the common-shift test of its reports
    finds it, false alarms stay rare on fault-free runs, and fusion without the assessment
    never flags anyone. Measured: 6 of the 12 observer-seeds flag it (3 of 12 before the
    common-shift test), after 3 to 44 s (median 17 s among them; the issue's aim of 2 s is
    far off: the receivers can check its reports only now and then); false alarms 0.26 %
    of healthy teammate-seconds fault-free."""
    ds, nominal = rows["biased", "fused"]["reliability"], rows["nominal", "fused"]["reliability"]
    assert ds["faulty_agent"] == "blue_2" and ds["onset_share"] == 1.0
    assert ds["detected_share"] >= 5 / 12
    assert ds["detection_delay_median_detected_s"] <= 25.0
    assert nominal["false_alarm_pct"] < 0.4
    assert rows["biased", "fused_none"]["reliability"]["detected_share"] == 0.0
