"""The braking lookahead (powervalve.valve.lookahead): its backup policy, its rollout against an
independent simulation, the physics it rests on, and what it buys on chains whose
potential couples q_a and q_u."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import powervalve as pv
from powervalve.model import isolation
from powervalve.model.integrate import rk4_step
from powervalve.valve import lookahead as braking
from powervalve.valve.lookahead import BrakingLookahead, brake, brake_samples

from .conftest import ROOT, default_run

DATA = Path(__file__).parent / "data"
PENDUBOT = ROOT / "examples" / "battery" / "pendubot.toml"


@pytest.mark.parametrize("seed", range(20))
def test_brake_is_one_constant_deceleration_that_ends_at_rest(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    v_a = rng.uniform(-2.0, 2.0, n)
    radius = float(rng.uniform(0.05, 5.0))
    dt = float(rng.choice([0.001, 0.005, 0.01]))
    steps = brake_samples(float(np.linalg.norm(v_a)), radius, dt)
    first = brake(v_a, radius, dt)
    v = v_a.copy()
    for _ in range(steps):
        a = brake(v, radius, dt)
        assert np.linalg.norm(a) <= radius * (1 + 1e-12)  # within the radius
        np.testing.assert_allclose(a, first, rtol=1e-9, atol=1e-12)  # the same every sample
        v = v + a * dt
    np.testing.assert_allclose(v, 0.0, atol=1e-12)  # at rest after a whole number of samples
    assert not brake(np.zeros(n), radius, dt).any()


def test_energy_is_conserved_once_the_actuated_joints_rest():
    """The backup's premise: with v_a = 0 and a_a = 0 the unactuated subsystem is
    conservative, even though U couples q_a and q_u (an independent RK4 simulation)."""
    sc = pv.load_scenario(PENDUBOT)
    system = sc.system()
    valve = pv.PowerValve(system, energy_limit=1.0, dt=0.005, mode="none")
    q = system.configuration({"shoulder": 0.7, "elbow": 0.4})
    v = np.zeros(system.nv)
    v[system.idx_u] = 1.5
    tr = pv.rollout(valve, lambda t, qa, va: np.zeros(1), q, v, duration=2.0, substeps=4)
    assert valve.kernel.gravity_separates is False
    swing = np.ptp(tr.energy) / (np.abs(tr.energy).max())
    assert swing < 1e-6
    # and it is not conserved when the shoulder moves (the test can fail)
    moved = pv.rollout(valve, lambda t, qa, va: np.array([2.0]), q, v, duration=2.0, substeps=4)
    assert np.ptp(moved.energy) / np.abs(moved.energy).max() > 1e-2


@pytest.mark.parametrize("radius", [0.0, 0.3, 2.0, 8.0])
def test_lookahead_matches_an_independent_rollout(radius):
    """peak() against pv.rollout with 16 RK4 substeps per sample and the brake applied per
    sample by a reference callable: the same largest E_u to 1e-3 of the energy swing.
    (Radius 0: no brake is allowed, and the lookahead coasts for its horizon.)"""
    sc = pv.load_scenario(PENDUBOT)
    # on the rest energy, which the brake's coarse steps resolve to 1e-3 of the swing; the
    # equilibrium's peak falls between them by 1.2e-3 at radius 0.3 (the fine grid's to see)
    system = sc.system().with_energy_reference("rest")
    dt = sc.dt
    q = system.configuration({"shoulder": 0.3, "elbow": -0.2})
    v = np.array([-0.8, 1.1])
    a_first = np.array([1.3])
    look = BrakingLookahead(system, dt)
    got, first = look.peak(q, v, a_first, radius)

    def policy(t: float, q_a: np.ndarray, v_a: np.ndarray) -> np.ndarray:
        return a_first if t < 0.5 * dt else brake(v_a, radius, dt)

    speed = abs(v[0] + a_first[0] * dt)
    duration = dt + (dt * brake_samples(speed, radius, dt) if radius > 0 else braking.HORIZON)
    ref = pv.rollout(
        pv.PowerValve(system, 1.0, dt, mode="none"),
        policy,
        q,
        v,
        duration=duration,
        substeps=16,
    )
    if radius > 0:
        assert abs(ref.v[-1][system.idx_a]).max() < 1e-9  # the brake ended at rest
    expected = ref.energy_peak.max()
    scale = np.ptp(np.concatenate(([ref.energy[0]], ref.energy_peak)))
    assert scale > 0.0
    assert abs(got - expected) <= 1e-3 * scale, (got, expected, scale)
    assert abs(first - ref.energy[1]) <= 1e-6 * scale


@pytest.mark.parametrize("scenario", ["battery/pendubot.toml", "vertical_arm_3link.toml"])
def test_merged_steps_of_the_brake_keep_its_accuracy(scenario, monkeypatch):
    """Far below the limit the brake's rest merges steps where a_u changes slowly (and,
    where E_u rises, nearly not at all): on random states its peak stays within 3x the
    error of the unmerged rollout, both against the same rollout converged (512 steps),
    with fewer steps. Rises merged where a_u changes by 3 % fail it on the pendubot
    (4.1x)."""
    sc = pv.load_scenario(ROOT / "examples" / scenario)
    system = sc.system()
    rng = np.random.default_rng(7)
    states = [(system.neutral() + rng.uniform(-0.5, 0.5, system.nq), rng.uniform(-1.5, 1.5, system.nv),
               rng.uniform(-2.0, 2.0, system.n_a), float(rng.choice([0.0, 0.3, 1.0, 3.0])))
              for _ in range(12)]  # fmt: skip

    def peaks(energy_limit, steps=braking.BRAKE_STEPS):
        monkeypatch.setattr(braking, "BRAKE_STEPS", steps)
        look = BrakingLookahead(system, sc.dt, energy_limit=energy_limit)
        return np.array([look.peak(q, v, a, r)[0] for q, v, a, r in states])

    exact, plain = peaks(None, 512), peaks(None)
    counted = []
    monkeypatch.setattr(braking, "rk4_step", lambda *a: (counted.append(1), rk4_step(*a))[1])
    merged = peaks(1e3)  # E_umax far above every state's E_u: merging allowed throughout
    merged_steps = len(counted)
    counted.clear()
    peaks(None)
    assert merged_steps < len(counted)
    assert np.abs(merged - exact).max() <= 3.0 * np.abs(plain - exact).max()


#: The one-sample valve's pendubot run is judged on its first seconds (its first move).
ONE_SAMPLE_SECONDS = 4.0
#: The lookahead's run with a continuous elbow: both moves' starts, where E_u rises.
CONTINUOUS_SECONDS = 10.0


@pytest.mark.xdist_group("battery")  # the default run is the battery's (default_run)
@pytest.mark.parametrize("elbow", ["revolute", "continuous"])
def test_pendubot_holds_with_the_lookahead_and_not_without(elbow):
    """Also with the passive elbow on a continuous joint (nq = 3, nv = 2)."""
    sc = pv.load_scenario(PENDUBOT)
    system = sc.system()
    if elbow == "continuous":
        urdf = (ROOT / "urdf" / "pendubot.urdf").read_text()
        urdf = urdf.replace(
            '<joint name="elbow" type="revolute">', '<joint name="elbow" type="continuous">'
        )
        system = pv.UnderactuatedSystem(pv.urdf.build_model(urdf), ["elbow"])
        assert (system.nq, system.nv) == (3, 2)
    limit = sc.energy_limit

    def run(duration=sc.duration, **kw):
        valve = pv.PowerValve(system, limit, sc.dt, **kw)
        return pv.rollout(
            valve,
            sc.reference(system),
            sc.initial_configuration(system),
            duration=duration,
            substeps=sc.substeps,
        )

    # the one-sample valve's excess comes in the first move (1.5 E_umax passed by 1.1 s)
    # the continuous elbow over both moves' starts (the second at 8 s): the battery runs
    # the revolute one whole
    held = default_run(PENDUBOT)[1] if elbow == "revolute" else run(CONTINUOUS_SECONDS)
    one_sample = run(ONE_SAMPLE_SECONDS, braking_lookahead=False)
    assert system.energy_reference == "equilibrium"  # the default where gravity couples
    assert held.energy_peak.max() <= limit * (1 + 1e-3)
    # the one-sample valve notices too late: 1.84 E_umax (on the rest energy, 5 and more)
    assert one_sample.energy_peak.max() > 1.5 * limit


@pytest.mark.parametrize("seed", [130, 173, 187])
def test_random_coupled_chains_that_ran_away_now_hold(seed):
    """Chains from the developers' random generator where the one-sample valve let E_u
    reach thousands of times the limit (reported as CANNOT_HOLD, but not held)."""
    sc = pv.load_scenario(DATA / f"coupled_chain_{seed}.toml")
    system = sc.system()

    def run(system=system, **kw):
        valve = pv.PowerValve(system, sc.energy_limit, sc.dt, **kw)
        return pv.rollout(
            valve,
            sc.reference(system),
            sc.initial_configuration(system),
            duration=sc.duration,
            substeps=sc.substeps,
        )

    held = run()
    assert held.energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    assert np.all(np.isfinite(held.a)) and np.all(np.isfinite(held.energy_peak))
    # the runaway was found on the rest energy (the default before the equilibrium's)
    rest = system.with_energy_reference("rest")
    assert run(rest).energy_peak.max() <= sc.energy_limit * (1 + 1e-3)
    assert run(rest, braking_lookahead=False).energy_peak.max() > 100 * sc.energy_limit


@pytest.mark.xdist_group("battery")  # the default run is the battery's (default_run)
def test_the_braking_radius_carries_over_and_reset_forgets_it():
    """Engaged, the lookahead keeps the radius its last check assumed (so the next brake is
    the tail of that check's rollout): a valve's next output depends on its history, and
    reset() (which rollout() calls) makes it that of a fresh valve again."""
    sc, tr = default_run(PENDUBOT)
    system = sc.system()
    valve = pv.PowerValve(system, sc.energy_limit, sc.dt)
    for k in range(len(tr.beta)):  # replay the run's states through the valve
        state = tr.q[k], tr.v[k], tr.a_ref[k]
        engaged = valve.strategy.guard.engaged_radius is not None
        carried = valve.filter(*state)
        if engaged:
            fresh = pv.PowerValve(system, sc.energy_limit, sc.dt).filter(*state)
            if not np.array_equal(carried.acceleration, fresh.acceleration):
                break
    else:
        pytest.fail("the carried braking radius never changed an output")
    valve.reset()
    np.testing.assert_array_equal(valve.filter(*state).acceleration, fresh.acceleration)


def test_lookahead_option_is_checked():
    sc = pv.load_scenario(PENDUBOT)
    system = sc.system()
    with pytest.raises(pv.ValveModeError, match="braking_lookahead"):
        pv.PowerValve(system, 0.01, 0.005, mode="paper", braking_lookahead=True)
    assert pv.PowerValve(system, 0.01, 0.005).braking_lookahead is True  # on: U couples
    crane = pv.load_scenario(ROOT / "examples" / "tower_crane_paper.toml").system()
    assert pv.PowerValve(crane, 0.01, 0.005).braking_lookahead is False  # off: U separates


def test_isolating_acceleration_stays_bounded_where_the_coupling_vanishes():
    """A chain whose actuated joint drives the unactuated one only centrifugally: M_ua is 0
    (to round-off) while C_ua v_a is not. Damped relative to |M_ua| itself, the isolating
    acceleration was 1e16 there and the default valve diverged; damped relative to the
    largest coupling the inertia allows, it stays bounded and every value stays finite.
    The run exceeds the bound (only braking v_a would stop the pumping, and the ball is
    small mid-move), and it reports so before it does."""
    sc = pv.load_scenario(DATA / "centrifugal_chain_202.toml")
    system = sc.system()
    tr = pv.rollout(
        pv.PowerValve(system, sc.energy_limit, sc.dt),
        sc.reference(system),
        sc.initial_configuration(system),
        duration=sc.duration,
        substeps=sc.substeps,
    )
    assert np.all(np.isfinite(tr.a)) and np.all(np.isfinite(tr.energy_peak))
    assert np.abs(tr.a).max() < 2.0 * np.abs(tr.a_ref).max()
    over = np.nonzero(tr.energy_peak > sc.energy_limit * (1 + 1e-3))[0]
    cannot = np.nonzero(tr.status == pv.ValveStatus.CANNOT_HOLD)[0]
    assert over.size and cannot.size and cannot[0] <= over[0]
    # the state where it blew up: M_ua vanishes, C_ua v_a does not, a_iso is bounded
    q, v = tr.q[133], tr.v[133]
    dyn = system.dynamics(q, v)
    assert np.abs(dyn.M_ua).max() < 1e-12 < np.abs(dyn.C_ua @ v[system.idx_a]).max()
    a_iso = system.isolating_acceleration(q, v)
    lam = isolation.ISOLATION_DAMPING * np.sqrt(np.trace(dyn.M_uu) * np.trace(dyn.M_aa))
    assert np.linalg.norm(a_iso) <= np.linalg.norm(dyn.C_ua @ v[system.idx_a]) / (2 * lam) * (
        1 + 1e-9
    )
