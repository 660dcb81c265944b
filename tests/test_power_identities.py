"""Finite-difference oracles: Ṁ = C + Cᵀ, and P_u = dE_u/dt along the true dynamics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv

from .conftest import (
    CRANE_UNACTUATED,
    CRANE_URDF,
    cart_pendulum_urdf,
    inertial,
    joint,
    random_state,
    write,
)


def free_flyer_arm_urdf() -> str:
    """A floating body carrying a 2-link arm (a free-flying robot in gravity)."""
    return (
        f'<robot name="flyer"><link name="base">{inertial(3.0, i=(0.05, 0.07, 0.09))}</link>'
        + joint("shoulder", "revolute", "base", "upper", axis="0 1 0", xyz="0.1 0 0.05")
        + f'<link name="upper">{inertial(1.0, "0.15 0 0", (0.002, 0.01, 0.01))}</link>'
        + joint("elbow", "revolute", "upper", "fore", axis="0 0 1", xyz="0.3 0 0")
        + f'<link name="fore">{inertial(0.6, "0.12 0 0", (0.001, 0.006, 0.006))}</link>'
        + "</robot>"
    )


def planar_urdf() -> str:
    """A planar base (nq = 4, nv = 3) with a passive pendulum hanging from it."""
    return (
        '<robot name="planar"><link name="world_link"/>'
        + '<joint name="base" type="planar"><parent link="world_link"/><child link="body"/>'
        + '<axis xyz="0 0 1"/></joint>'
        + f'<link name="body">{inertial(2.0, i=(0.02, 0.02, 0.03))}</link>'
        + joint("hang", "continuous", "body", "bob", axis="1 0 0", effort=0)
        + f'<link name="bob">{inertial(0.5, "0 0.2 0", (0.003, 0.001, 0.003))}</link>'
        + "</robot>"
    )


def _systems(tmp_path):
    yield "crane", pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED)
    yield (
        "cart-pendulum (continuous)",
        pv.UnderactuatedSystem.from_urdf(
            write(tmp_path, cart_pendulum_urdf(), "cp.urdf"), ["pendulum"]
        ),
    )
    yield (
        "free-flyer arm (base unactuated)",
        pv.UnderactuatedSystem.from_urdf(
            write(tmp_path, free_flyer_arm_urdf(), "ff.urdf"), ["root_joint"], free_flyer=True
        ),
    )
    yield (
        "free-flyer arm (elbow unactuated)",
        pv.UnderactuatedSystem.from_urdf(
            write(tmp_path, free_flyer_arm_urdf(), "ff2.urdf"), ["elbow"], free_flyer=True
        ),
    )
    yield (
        "planar base + pendulum",
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, planar_urdf(), "pl.urdf"), ["hang"]),
    )


def test_mdot_equals_c_plus_ct(tmp_path):
    rng = np.random.default_rng(3)
    h = 1e-6
    for name, s in _systems(tmp_path):
        m, d = s.model, s.data
        for _ in range(10):
            q, v = random_state(s, rng)
            Mp = pin.crba(m, d, pin.integrate(m, q, v * h)).copy()
            Mm = pin.crba(m, d, pin.integrate(m, q, -v * h)).copy()
            Mdot = (Mp - Mm) / (2 * h)
            C = pin.computeCoriolisMatrix(m, d, q, v)
            np.testing.assert_allclose(
                Mdot, C + C.T, atol=1e-6 * max(1.0, np.abs(Mdot).max()), err_msg=name
            )


def _energy_derivative(s, q, v, a_a, h=1e-5):
    """dE_u/dt by central differences along the true dynamics (second-order Taylor steps)."""
    acc = s.acceleration(q, v, a_a)

    def E_at(tau):
        qt = pin.integrate(s.model, q, v * tau + 0.5 * acc * tau * tau)
        return s.energy(qt, v + acc * tau)

    return (E_at(h) - E_at(-h)) / (2 * h)


def test_power_is_energy_rate_on_several_chains(tmp_path):
    rng = np.random.default_rng(4)
    for name, s in _systems(tmp_path):
        for _ in range(15):
            q, v = random_state(s, rng)
            a_a = rng.uniform(-3, 3, s.n_a)
            P = s.power(q, v, a_a)
            fd = _energy_derivative(s, q, v, a_a)
            assert P == pytest.approx(fd, rel=1e-5, abs=1e-6), name
            # and the affine form P_u = wᵀ a_a + b is the same number
            dyn = s.dynamics(q, v)
            assert float(dyn.w @ a_a + dyn.b) == pytest.approx(P, rel=1e-12, abs=1e-12)
            # F_u of eq. (9), and P_u = v_uᵀ F_u + P_g
            F = s.virtual_force(q, v, a_a)
            assert float(v[s.idx_u] @ F) + dyn.gravity_power == pytest.approx(
                P, rel=1e-10, abs=1e-12
            )


def test_gravity_power_is_needed_when_u_does_not_separate(tmp_path):
    """With the elbow unactuated on a free-flyer arm, U does not split into U_a + U_u:
    dropping P_g would break P_u = dE_u/dt (so that term is not decoration)."""
    s = pv.UnderactuatedSystem.from_urdf(
        write(tmp_path, free_flyer_arm_urdf()), ["shoulder"], free_flyer=True
    )
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(10):
        q, v = random_state(s, rng)
        a_a = rng.uniform(-3, 3, s.n_a)
        dyn = s.dynamics(q, v)
        fd = _energy_derivative(s, q, v, a_a)
        assert s.power(q, v, a_a) == pytest.approx(fd, rel=1e-5, abs=1e-6)
        worst = max(worst, abs(dyn.gravity_power))
    assert worst > 1e-2


def test_unactuated_acceleration_solves_eq7(crane):
    rng = np.random.default_rng(6)
    for _ in range(10):
        q, v = random_state(crane, rng)
        a_a = rng.uniform(-2, 2, 2)
        a = crane.acceleration(q, v, a_a)
        tau = pin.rnea(crane.model, crane.data, q, v, a)
        np.testing.assert_allclose(tau[crane.idx_u], 0.0, atol=1e-10)  # eq. (7): no torque on q_u
        np.testing.assert_allclose(a[crane.idx_a], a_a)


class _IsolatingValve(pv.PowerValve):
    """Mode "none" applied to a_iso instead of the reference: F_u = 0 at every sample."""

    def filter(self, q, v, a_ref):
        return super().filter(q, v, self.system.isolating_acceleration(q, v))


def test_isolating_acceleration_conserves_unactuated_energy(crane):
    """a_a = a_iso (F_u = 0) keeps E_u constant; a_a = 0 does not (so the test can fail)."""
    q0 = crane.configuration({"trolley": 0.4, "swing_radial": 0.08, "swing_tangential": -0.05})
    v0 = np.array([0.6, 0.2, 0.0, 0.3])
    zero = pv.CallableReference(lambda t, qa, va: np.zeros(2))

    def drift(valve_class, dt=0.0005):
        valve = valve_class(crane, energy_limit=1.0, dt=dt, mode="none")
        tr = pv.rollout(valve, zero, q0, v0, duration=1.0, substeps=2)
        return np.ptp(np.concatenate([tr.energy, tr.energy_peak])) / tr.energy[0]

    assert drift(_IsolatingValve) < 2e-3
    assert drift(pv.PowerValve) > 5e-2
    # what drift there is comes from holding a_iso over a sample: it halves with dt
    assert drift(_IsolatingValve, 0.00025) < 0.6 * drift(_IsolatingValve)
