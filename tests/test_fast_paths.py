"""Every fast path agrees with the straightforward computation to 1e-10."""

from __future__ import annotations

import numpy as np
import pytest

import powervalve as pv
from powervalve.model.linalg import negated_solver
from powervalve.valve import lookahead as braking
from powervalve.valve import tuning as valve_mod
from powervalve.valve.kernel import HEUN, TAYLOR
from powervalve.valve.modes import predictive as predictive_mod
from powervalve.valve.modes.paper import solve_coupling as _solve_coupling

from .conftest import CRANE_UNACTUATED, CRANE_URDF, cart_pendulum_urdf, random_state, write
from .test_power_identities import free_flyer_arm_urdf


def systems(tmp_path):
    yield pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    yield pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])
    yield pv.UnderactuatedSystem.from_urdf(
        write(tmp_path, free_flyer_arm_urdf(), "f.urdf"), ["shoulder"], free_flyer=True
    )
    yield pv.UnderactuatedSystem.from_urdf(
        write(tmp_path, free_flyer_arm_urdf(), "g.urdf"), ["root_joint"], free_flyer=True
    )


def test_valve_evaluation_matches_system_dynamics(tmp_path):
    rng = np.random.default_rng(7)
    for s in systems(tmp_path):
        ev = pv.PowerValve(s, 1.0, 0.005).kernel
        for _ in range(10):
            q, v = random_state(s, rng)
            dyn = s.dynamics(q, v)
            st = ev.evaluate(q, v)
            assert st.E == pytest.approx(dyn.energy, rel=1e-10, abs=1e-12)
            np.testing.assert_allclose(st.w, dyn.w, rtol=1e-10, atol=1e-12)
            assert st.b == pytest.approx(dyn.b, rel=1e-10, abs=1e-12)
            response = ev.response(st)
            a_a = rng.uniform(-2, 2, s.n_a)
            np.testing.assert_allclose(
                -(response.K @ a_a + response.k),
                s.unactuated_acceleration(q, v, a_a),
                rtol=1e-10,
                atol=1e-10,
            )
            # RNEA polarization against the Coriolis matrix: C_ua v_a
            np.testing.assert_allclose(st.C_ua_va, dyn.C_ua @ v[s.idx_a], rtol=1e-10, atol=1e-12)


def test_energy_and_power_alone_match_system_dynamics(tmp_path):
    """energy_power() (modes "paper" and "none"): T_u from the body velocities the second
    RNEA pass leaves, U from one pass where it separates; against CRBA + Coriolis matrix."""
    rng = np.random.default_rng(17)
    for s in systems(tmp_path):
        ev = pv.PowerValve(s, 1.0, 0.005, mode="none").kernel
        for _ in range(10):
            q, v = random_state(s, rng)
            a_a = rng.uniform(-2, 2, s.n_a)
            dyn = s.dynamics(q, v)
            e = ev.energy_power(q, v, a_a)
            assert e.E == pytest.approx(dyn.energy, rel=1e-10, abs=1e-12)
            assert e.P_ref == pytest.approx(s.power(q, v, a_a), rel=1e-10, abs=1e-12)
            assert e.P_paper == pytest.approx(e.P_ref - dyn.gravity_power, rel=1e-10, abs=1e-12)


def test_paper_mode_step_is_eq_10(tmp_path):
    """Mode "paper" takes a = a_ref + (β − 1) M_ua⁻¹ r_u and P_u = β P_paper + P_g; here eq.
    (10) and P_u straight from the partitioned dynamics, on active and inactive steps."""
    rng = np.random.default_rng(18)
    active = 0
    for s in systems(tmp_path):
        if s.n_u != s.n_a:
            continue
        for _ in range(20):
            q, v = random_state(s, rng)
            dyn = s.dynamics(q, v)
            a_ref = rng.uniform(-2, 2, s.n_a)
            P_paper = float(dyn.w @ a_ref + dyn.b) - dyn.gravity_power
            limit = dyn.energy + 0.005 * P_paper * rng.uniform(0.2, 1.5)
            out = pv.PowerValve(s, max(limit, 1e-6), 0.005, mode="paper").filter(q, v, a_ref)
            P_max = (max(limit, 1e-6) - dyn.energy) / 0.005
            if P_paper > P_max:
                active += 1
                beta = P_max / P_paper
                a = beta * a_ref + (beta - 1.0) * np.linalg.solve(dyn.M_ua, dyn.C_ua @ v[s.idx_a])
                assert out.active and out.beta == pytest.approx(beta, rel=1e-10)
                np.testing.assert_allclose(out.acceleration, a, rtol=1e-9, atol=1e-9)
                assert out.power == pytest.approx(float(dyn.w @ a + dyn.b), rel=1e-8, abs=1e-9)
            else:
                assert not out.active
                np.testing.assert_array_equal(out.acceleration, a_ref)
    assert active > 10


def test_far_gate_gives_what_the_full_prediction_gives(tmp_path, monkeypatch):
    """Far below the limit the default mode skips the end-state prediction; the step it
    returns is the one the prediction accepts, and its bound lies above the prediction."""
    rng = np.random.default_rng(19)
    skipped = 0
    for s in systems(tmp_path):
        for _ in range(20):
            q, v = random_state(s, rng, 0.5)
            a_ref = rng.uniform(-1, 1, s.n_a)
            E = s.energy(q, v)
            limit = abs(E) * rng.uniform(1.0, 4.0) + 1e-3
            # each on a copy of the system that has tracked nothing yet: where E_u is measured
            # about a moving equilibrium, each posture is tracked from the one before, equal
            # only within Newton's tolerance, and the search's choices can amplify that
            # (1.4e-8 on the free-flyer arm, whose candidates' end states differ by 1e-3)
            fast = pv.PowerValve(s.with_model(s.model), limit, 0.005, braking_lookahead=False)
            fast = fast.filter(q, v, a_ref)
            monkeypatch.setattr(predictive_mod, "FAR_FRACTION", -np.inf)
            full = pv.PowerValve(s.with_model(s.model), limit, 0.005, braking_lookahead=False)
            full = full.filter(q, v, a_ref)
            monkeypatch.undo()
            np.testing.assert_array_equal(fast.acceleration, full.acceleration)
            assert (fast.status, fast.active) == (full.status, full.active)
            if fast.predicted_peak != full.predicted_peak:
                skipped += 1
                assert fast.predicted_peak >= full.predicted_peak
    assert skipped > 10


def test_prediction_matches_the_dynamics_at_the_predicted_state(tmp_path):
    """predict() takes P_u at the end state from two RNEA passes; here from system.power
    (CRBA + Coriolis matrix + gravity) at the same state, Taylor and Heun end states."""
    import pinocchio as pin

    rng = np.random.default_rng(9)
    dt = 0.005
    for s in systems(tmp_path):
        ev = pv.PowerValve(s, 1.0, dt).kernel
        for k in range(20):
            q, v = random_state(s, rng)
            a_a = rng.uniform(-2, 2, s.n_a)
            st = ev.evaluate(q, v)
            response = ev.response(st)
            heun = k % 2 == 1
            brake = float(np.linalg.norm(a_a))
            P0 = float(st.w @ a_a) + st.b
            prediction = ev.predict(st, a_a, P0, dt, response, HEUN if heun else TAYLOR, brake)
            E1 = prediction.f
            acc = s.acceleration(q, v, a_a)
            q1 = pin.integrate(s.model, q, v * dt + acc * (0.5 * dt * dt))
            v1 = v + acc * dt
            if heun:
                acc1 = s.acceleration(q1, v1, a_a)
                q1 = pin.integrate(s.model, q, v * dt + dt * dt * (acc / 3 + acc1 / 6))
                v1 = v + 0.5 * dt * (acc + acc1)
            P1 = s.power(q1, v1, a_a)
            E1_ref = st.E + 0.5 * dt * (P0 + P1)
            if P0 > 0.0 > P1:
                E1_ref = max(E1_ref, st.E + 0.5 * P0 * (P0 * dt / (P0 - P1)))
            Pg0, Pg1 = s.gravity_power(q, v), s.gravity_power(q1, v1)
            flow = abs(P0 - Pg0) + abs(Pg0) + abs(P1 - Pg1) + abs(Pg1)
            E1_ref += (
                valve_mod.PREDICTION_MARGIN * dt * abs(P1 - P0) + valve_mod.FLOW_MARGIN * dt * flow
            )
            if Pg1 > 0.0 and brake > 0.0:  # the braking reserve (coupled potentials)
                t_brake = min(np.linalg.norm(v1[s.idx_a]) / brake, braking.HORIZON)
                E1_ref += valve_mod.BRAKING_RESERVE * Pg1 * t_brake
            assert E1 == pytest.approx(E1_ref, rel=1e-10, abs=1e-12)
            assert prediction.flow == pytest.approx(flow, rel=1e-10, abs=1e-12)
            # the start-state bound reports the same flow as a prediction whose end equals its
            # start (the kinetic part |P_u − P_g| and |P_g| at both ends)
            a_u = s.unactuated_acceleration(q, v, a_a)
            _, far_flow = ev.far_bound(st, a_a, P0, dt, a_u, brake)
            assert far_flow == pytest.approx(2 * abs(P0 - Pg0) + 2 * abs(Pg0), rel=1e-10, abs=1e-12)


def test_closed_form_solves_match_lapack():
    rng = np.random.default_rng(8)
    for n in (1, 2, 3):
        for _ in range(50):
            X = rng.normal(size=(n, n))
            A = X @ X.T + 0.1 * np.eye(n)
            r = rng.normal(size=n)
            np.testing.assert_allclose(
                negated_solver(n)(A, r), -np.linalg.solve(A, r), rtol=1e-10, atol=1e-12
            )
            B = rng.normal(size=(n, n)) + 2 * np.eye(n)
            a, c = rng.normal(size=n), rng.normal()
            np.testing.assert_allclose(
                _solve_coupling(B, r, a, c), a + c * np.linalg.solve(B, r), rtol=1e-10, atol=1e-12
            )
    assert _solve_coupling(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2), np.zeros(2), 1.0) is None


def test_default_substeps_agree_with_a_fine_integration():
    """3 RK4 substeps (the default) against 20, on the paper's scenario."""
    from .conftest import PAPER_TOML

    sc = pv.load_scenario(PAPER_TOML)
    s = sc.system()
    q0 = sc.initial_configuration(s)
    runs = [
        pv.rollout(
            pv.PowerValve(s, 0.025, 0.005, mode="paper"),
            sc.reference(s),
            q0,
            duration=8.0,
            substeps=n,
        )
        for n in (3, 20)
    ]
    np.testing.assert_allclose(runs[0].q, runs[1].q, atol=1e-8)
    np.testing.assert_allclose(runs[0].energy, runs[1].energy, atol=1e-9)


def test_gufunc_solve_matches_numpy_and_raises_on_singular():
    from powervalve.model.linalg import solve

    rng = np.random.default_rng(10)
    for n in (1, 2, 6):
        A = rng.normal(size=(n, n)) + 3 * np.eye(n)
        for b in (rng.normal(size=n), rng.normal(size=(n, 4))):
            np.testing.assert_allclose(solve(A, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))


def test_isolating_solution_uses_the_smaller_system_and_agrees():
    """Wide M_ua (n_a > n_u, e.g. a free-flyer base): the n_u × n_u form equals the
    n_a × n_a damped least squares."""
    from powervalve.model.isolation import ISOLATION_DAMPING, isolating_solution

    rng = np.random.default_rng(11)
    for n_u, n_a in ((1, 3), (2, 5), (6, 32), (3, 3), (4, 2)):
        A = rng.normal(size=(n_u, n_a))
        r = rng.normal(size=n_u)
        for coupling2 in (
            float(np.sum(A * A)),
            float(np.sum(A * A)) * rng.uniform(1.0, 100.0),
        ):  # ≥ |M_ua|²
            lam2 = ISOLATION_DAMPING**2 * coupling2
            primal = -np.linalg.solve(A.T @ A + lam2 * np.eye(n_a), A.T @ r)
            # to 1e-10 of the solution's norm (the n_a × n_a form is the worse conditioned one)
            got = isolating_solution(A, r, coupling2)
            np.testing.assert_allclose(got, primal, rtol=0, atol=1e-10 * np.linalg.norm(primal))
