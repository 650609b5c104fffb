"""The paper's hydraulic reproductions (Figs. 5 and 6) against the issue's targets.

Targets not yet met are marked ``xfail(strict=True)`` with the measured
figure: the test fails loudly the day a change meets the target, so the
marker and README must then be updated.
"""

import pytest

import fluidamp


@pytest.fixture(scope="module")
def runs():
    return {sc.name: fluidamp.simulate(sc, allow_divergence=True).summary for sc in fluidamp.paper_scenarios()}


def test_reproductions_run_to_the_end(runs):
    for name, s in runs.items():
        assert s["diverged_at_s"] is None, name
        assert s["sim_time_s"] == pytest.approx(10.0)


def test_free_load_tracks_within_7_percent(runs):
    # Measured 0.064 at 1 kHz with the 100 Hz spool (README); guards against regressions.
    assert runs["hydraulic_free_load"]["force_tracking_rms_ratio"] < 0.07


@pytest.mark.xfail(strict=True, reason="target 0.05 not met: measured 0.064 (free load), 7.5 (wall) at 1 kHz with the 100 Hz spool")
def test_force_tracking_target_1khz(runs):
    for s in runs.values():
        assert s["force_tracking_rms_ratio"] <= 0.05


@pytest.mark.xfail(strict=True, reason="not passive by eq. 4 with c^2 = W(0): min ∫P_total = -0.16 J (free load), -178 J (wall)")
def test_reproductions_passive(runs):
    for s in runs.values():
        assert s["passive"]
