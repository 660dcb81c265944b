"""The default valve on a battery of chains where the unfiltered reference exceeds the limit
many times over; and where the paper's formula fails or is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import powervalve as pv

from .conftest import ROOT, default_run

#: The module's fixtures are expensive: its tests share one xdist worker (pyproject's
#: --dist loadgroup), so that they are computed once.
pytestmark = pytest.mark.xdist_group("battery")

BATTERY = ROOT / "examples" / "battery"
CHAINS = {
    # scenario: how the paper's mode behaves there (DESIGN §3)
    "overhead_crane_3d": "diverges",
    "double_pendulum_crane": "refused",  # M_ua is 2 x 1
    "passive_elbow_arm": "refused",  # M_ua is 1 x 2
    "cart_pendulum": "overshoots",  # beta unbounded as P_u -> 0
    "tower_crane_brisk": "diverges",
    "pendubot": "diverges",  # the potential couples q_a and q_u: the braking lookahead's case
}
#: Chains whose potential couples q_a and q_u. There the braking lookahead reports
#: CANNOT_HOLD conservatively: where even braking at once is predicted to exceed the limit
#: within the brake, although the run then holds it.
COUPLED = {"pendubot"}
#: How long the unfiltered baselines run [s]: each passes 10 x E_umax within 0.24 s, the
#: pendubot (whose swing builds up over its first move) at 8.85 s.
UNFILTERED_SECONDS = {"pendubot": 12.0}
UNFILTERED_DEFAULT_SECONDS = 2.0


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in CHAINS:
        sc, default = default_run(BATTERY / f"{name}.toml")
        seconds = UNFILTERED_SECONDS.get(name, UNFILTERED_DEFAULT_SECONDS)
        baseline = dataclasses.replace(sc, duration=min(sc.duration, seconds))
        out[name] = (sc, pv.simulate(baseline, mode="none"), default)
    return out


@pytest.mark.parametrize("name", CHAINS)
def test_unfiltered_exceeds_many_times(runs, name):
    sc, none, _ = runs[name]
    assert none.peak_energy > 10 * sc.energy_limit


@pytest.mark.parametrize("name", CHAINS)
def test_default_valve_holds_the_bound_on_the_fine_grid(runs, name):
    sc, _, tr = runs[name]
    assert tr.mode == pv.DEFAULT_MODE
    assert tr.energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    for arr in (tr.q, tr.v, tr.a, tr.energy, tr.energy_peak, tr.power, tr.beta):
        assert np.all(np.isfinite(arr))
    if name in COUPLED:
        assert tr.cannot_hold_steps < 0.05 * tr.status.size
    else:
        assert tr.cannot_hold_steps == 0


@pytest.mark.parametrize("name", CHAINS)
def test_actuated_joints_reach_their_final_targets(runs, name):
    sc, _, tr = runs[name]
    system = sc.system()
    final = sc.reference(system).target(sc.duration)[system.iq_a]
    assert np.abs(tr.q[-1][system.iq_a] - final).max() < 0.01
    assert np.abs(tr.v[-1][system.idx_a]).max() < 0.01


@pytest.mark.parametrize("name", CHAINS)
def test_acceleration_stays_in_the_admissible_ball(runs, name):
    """|a*| never exceeds max(|a_ref|, |a_iso|): no blow-up."""
    sc, _, tr = runs[name]
    system = sc.system()
    for k in range(0, len(tr.beta), 3):
        a = tr.a[k][system.idx_a]
        a_iso = system.isolating_acceleration(tr.q[k], tr.v[k])
        bound = max(np.linalg.norm(tr.a_ref[k]), np.linalg.norm(a_iso))
        assert np.linalg.norm(a) <= bound * (1 + 1e-9) + 1e-12


@pytest.mark.parametrize("name", [n for n, how in CHAINS.items() if how == "refused"])
def test_paper_mode_is_refused_where_m_ua_is_not_square(name):
    sc = pv.load_scenario(BATTERY / f"{name}.toml")
    with pytest.raises(pv.ScenarioError, match="needs a square M_ua"):
        pv.simulate(sc, mode="paper")


@pytest.mark.parametrize("name", [n for n, how in CHAINS.items() if how == "diverges"])
def test_paper_mode_diverges_on_brisk_chains(name):
    """Eq. (10) with a near-singular M_ua drives the run chaotic: it diverges, or leaves
    E_u an order of magnitude or more over the bound (which one depends on round-off; the
    pendubot's swing about its equilibrium reached 31 E_umax)."""
    sc = pv.load_scenario(BATTERY / f"{name}.toml")
    try:
        tr = pv.simulate(sc, mode="paper")
    except pv.NonFiniteError as exc:
        assert "diverged" in str(exc)
    else:
        assert tr.peak_energy > 10 * sc.energy_limit


def test_paper_mode_overshoots_on_the_cart_pendulum():
    sc = pv.load_scenario(BATTERY / "cart_pendulum.toml")
    tr = pv.simulate(sc, mode="paper")
    # where P_u -> 0 at the limit, eq. (10)'s beta = P_max / P_u leaves [0, 1] by far and
    # amplifies the reference; the run is chaotic there, so only the orders are asserted
    assert tr.beta.min() < -10 and tr.beta.max() > 10
    assert np.abs(tr.a[:, 0]).max() > 10 * np.abs(tr.a_ref).max()
    assert tr.peak_energy > 10 * sc.energy_limit


@pytest.mark.parametrize(
    "path, swing",
    [
        (
            ROOT / "examples" / "tower_crane_paper.toml",
            {"trolley": 0.3, "swing_radial": 0.25, "swing_tangential": 0.1},
        ),
        (BATTERY / "cart_pendulum.toml", {"pendulum": 0.5}),
        (BATTERY / "tower_crane_brisk.toml", {"swing_radial": 0.25, "swing_tangential": 0.1}),
        (BATTERY / "double_pendulum_crane.toml", {"hook_swing": 0.3}),
    ],
)
def test_started_above_the_limit_it_comes_down_and_never_rises(path, swing):
    """Recovery by damping injection: down to the limit, never rising, and no runaway of the
    actuated joints. (Known limit, in the README: on the 3-D overhead crane it stops above
    the limit once the reference has settled; see the next test.)"""
    sc = pv.load_scenario(path)
    system = sc.system()
    valve = sc.valve(system, pv.DEFAULT_MODE)
    q0 = system.configuration({**sc.initial, **swing})
    tr = pv.rollout(valve, sc.reference(system), q0, duration=sc.duration)
    L = sc.energy_limit
    assert tr.energy[0] > 5 * L
    above = np.nonzero(tr.energy[:-1] <= L)[0]
    assert above.size, "E_u never came down to the limit"
    k = int(above[0])
    # never rises on the way down (fine grid, to 1e-5 of the limit: the accuracy of the
    # valve's prediction), then stays within the bound
    assert np.all(tr.energy_peak[:k] - tr.energy[:k] <= 1e-5 * L)
    assert np.all(np.diff(tr.energy[: k + 1]) <= 1e-5 * L)
    assert tr.energy_peak[k:].max() <= L * (1 + 1e-3)
    assert np.all(tr.status[:k] != pv.ValveStatus.CANNOT_HOLD)
    assert np.mean(tr.status[:k] == pv.ValveStatus.RECOVERING) > 0.9
    assert_converged(sc, tr)


def assert_converged(sc: pv.Scenario, tr: pv.Trajectory, tol: float = 0.01) -> None:
    for joint, goal in sc.targets[-1][1].items():
        assert abs(tr.coordinate(joint)[-1] - goal) < tol, joint


def test_recovery_on_the_overhead_crane_never_rises_and_does_not_run_away():
    """Started at 16x the limit, E_u falls while the reference moves and then stays (the
    ball max(|a_ref|, |a_iso|) is nearly empty once the reference has settled); the bridge
    and the trolley still reach their targets."""
    sc = pv.load_scenario(BATTERY / "overhead_crane_3d.toml")
    system = sc.system()
    q0 = system.configuration({**sc.initial, "swing_x": 0.2, "swing_y": 0.15})
    tr = pv.rollout(sc.valve(system), sc.reference(system), q0, duration=sc.duration)
    L = sc.energy_limit
    assert tr.energy[0] > 15 * L
    assert np.all(tr.energy_peak - tr.energy[:-1] <= 1e-5 * L)
    assert tr.energy[-1] < 0.25 * tr.energy[0]
    assert tr.cannot_hold_steps == 0
    assert_converged(sc, tr)


def test_shedding_option_lowers_residual_energy_and_keeps_the_bound():
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml")
    system = sc.system()
    q0 = sc.initial_configuration(system)
    plain = pv.rollout(pv.PowerValve(system, 0.025, 0.005), sc.reference(system), q0, duration=20.0)
    shed = pv.rollout(
        pv.PowerValve(system, 0.025, 0.005, shed_time=0.5),
        sc.reference(system),
        q0,
        duration=20.0,
    )
    assert shed.energy_peak.max() <= 0.025 * (1 + 1e-3)
    assert shed.energy[-1] < 0.9 * plain.energy[-1]
    with pytest.raises(pv.ValveModeError, match="shed_time"):
        pv.PowerValve(system, 0.025, 0.005, mode="paper", shed_time=0.5)


def test_automatic_shedding_is_off_where_the_equilibrium_does_not_move(runs):
    """shed_time "auto" (the default) sheds only where the equilibrium moves with q_a: on
    the crane the default valve is the one without shedding, to the bit; on the pendubot it
    sheds, and leaves less swing at the end (0.026 against 0.085 E_umax) within the bound."""
    sc = pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml")
    system = sc.system()
    q0 = sc.initial_configuration(system)

    def run(scenario, system, q0, duration, **kw):
        valve = pv.PowerValve(system, scenario.energy_limit, scenario.dt, **kw)
        return pv.rollout(valve, scenario.reference(system), q0, duration=duration,
                          substeps=scenario.substeps)  # fmt: skip

    default, off = run(sc, system, q0, 4.0), run(sc, system, q0, 4.0, shed_time=None)
    assert pv.PowerValve(system, 0.025, 0.005).shed_time == "auto"
    np.testing.assert_array_equal(default.a, off.a)
    sc, _, default = runs["pendubot"]
    system = sc.system()
    off = run(sc, system, sc.initial_configuration(system), sc.duration, shed_time=None)
    assert default.energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    assert default.energy[-1] < 0.5 * off.energy[-1]
    with pytest.raises(pv.ConfigurationError, match="shed_time"):
        pv.PowerValve(system, 0.025, 0.005, shed_time=-1.0)
