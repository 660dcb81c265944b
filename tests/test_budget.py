"""The braking guard's rollout budget: bounded work per step, the bound kept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import powervalve as pv
from powervalve.valve.budget import next_blend, secant

PENDUBOT = Path(__file__).resolve().parents[1] / "examples" / "battery" / "pendubot.toml"


def test_the_next_blend_stays_on_its_side():
    # accepted: never below what held; failed: always below what failed
    for s in (0.0, 0.3, 0.9):
        for slope in (0.0, 0.5, 10.0):
            for G, aim in ((0.9, 1.0), (1.0, 0.9)):
                up = next_blend(s, G, slope, aim, True)
                assert s <= up <= 1.0
                if s > 0.0:
                    assert 0.0 <= next_blend(s, G, slope, aim, False) < s
    assert next_blend(1.0, 0.5, 1.0, 0.9, True) == 1.0
    # along a known slope it aims at the aim: G(s) = 0.5 + s, aim 0.8 → s = 0.3
    assert next_blend(0.1, 0.6, 1.0, 0.8, True) == pytest.approx(0.3)
    assert next_blend(0.5, 1.0, 1.0, 0.8, False) == pytest.approx(0.3)


def test_secant_keeps_the_old_slope_where_two_points_give_none():
    assert secant(0.2, 1.0, 0.4, 1.2, 7.0) == pytest.approx(1.0)
    assert secant(0.2, 1.0, 0.2, 1.5, 7.0) == 7.0  # the same blend twice
    assert secant(0.2, 1.0, 0.4, 0.9, 7.0) == 7.0  # falling: noise across states


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2"])
def test_a_bad_budget_is_refused(crane, value):
    with pytest.raises(pv.ConfigurationError, match="rollout_budget"):
        pv.PowerValve(crane, 1.0, 0.005, rollout_budget=value)


def rollouts_per_step(budget):
    """The pendubot's scenario (gravity couples: the lookahead runs), rollouts per step, over
    its first move and the start of its second (the first 10 s)."""
    sc = pv.load_scenario(PENDUBOT)
    system = sc.system()
    valve = pv.PowerValve(system, sc.energy_limit, sc.dt, rollout_budget=budget)
    guard = valve.strategy.guard
    counts = []
    step = valve.filter

    def counted(q, v, a_ref, *, certified=False):
        out = step(q, v, a_ref, certified=certified)
        counts.append(guard.rollouts)
        return out

    valve.filter = counted
    tr = pv.rollout(valve, sc.reference(system), sc.initial_configuration(system),
                    duration=10.0)  # fmt: skip
    return tr, np.array(counts)


def test_the_budget_bounds_most_steps_and_keeps_the_bound():
    bounded_tr, bounded = rollouts_per_step(2)
    full_tr, full = rollouts_per_step(None)
    for tr in (bounded_tr, full_tr):
        assert tr.peak_ratio <= 1.0 + 1e-3
    checked = bounded[bounded > 0]
    assert np.median(checked) <= 2
    # beyond the budget only where no certificate covers the step (a few transitions)
    assert np.mean(checked > 2) < 0.1
    assert np.mean(full[full > 0] > 2) > np.mean(checked > 2)


@pytest.mark.slow
def test_round_off_alone_does_not_send_a_step_to_the_full_search():
    """tiago_dual's bench run holds E_u at the target, where every rollout peaks within E_u's
    round-off (1e-12 of E_umax) above it: those checks hold (ROUNDOFF_RISE), so no step
    spends more than the budget's two rollouts (before, 11 steps ran the full search: 4 or 5
    rollouts), and the run stays under the bound."""
    from powervalve.apps.bench_runs import run_steps
    from powervalve.model import robots

    tiago = robots.load("tiago_dual", ["root_joint"], free_flyer=True)
    row = run_steps("tiago_dual", tiago, duration=1.0)
    assert max(row.rollouts) <= 2, row.rollouts
    assert row.peak_ratio <= 1.0
