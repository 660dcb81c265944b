"""The rollouts' fast kernel (eq. 7 by one ABA on an armature copy, E_u without M) against
an oracle built from the full M, the nonlinear effects and the potential energy alone."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv
from powervalve.model.held_dynamics import HeldDynamics
from powervalve.model.joint_values import random_configuration

from .conftest import inertial, joint

KINDS = ("revolute", "prismatic", "continuous")
AXES = ("1 0 0", "0 1 0", "0 0 1", "0.6 0.8 0", "0 0.6 0.8")


def random_chain(rng: np.random.Generator, n: int) -> tuple[str, list[str]]:
    """A serial chain of n joints of random kinds and axes, and its joint names."""
    links, joints, names = ['<link name="l0">' + inertial(1.5) + "</link>"], [], []
    for i in range(n):
        kind = KINDS[rng.integers(len(KINDS))]
        length = rng.uniform(0.1, 0.5)
        joints.append(joint(f"j{i}", kind, f"l{i}", f"l{i + 1}", axis=AXES[rng.integers(5)],
                            xyz=f"{rng.uniform(-0.2, 0.2):.3f} 0 {-length:.3f}"))  # fmt: skip
        inertia = tuple(rng.uniform(1e-3, 5e-2, 3))
        links.append(f'<link name="l{i + 1}">'
                     f"{inertial(rng.uniform(0.2, 3.0), f'0 0 {-length:.3f}', inertia)}</link>")  # fmt: skip
        names.append(f"j{i}")
    return '<robot name="chain">' + "".join(links) + "".join(joints) + "</robot>", names


def systems(seed: int):
    """Random chains, fixed and floating, some with armature, with random unactuated sets."""
    rng = np.random.default_rng(seed)
    for k in range(12):
        urdf, names = random_chain(rng, int(rng.integers(2, 6)))
        floating = k % 3 == 2
        model = (
            pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
            if floating
            else pin.buildModelFromXML(urdf)
        )
        if k % 2:  # armature on every joint, the unactuated ones included
            model.armature = rng.uniform(0.0, 0.5, model.nv)
        joints = (["root_joint"] if floating else []) + names
        if floating and k % 2:  # the base actuated, a joint passive
            unactuated = [names[int(rng.integers(len(names)))]]
        elif floating:  # the base passive (a legged robot in flight)
            unactuated = ["root_joint"]
        else:
            unactuated = sorted(rng.choice(joints, int(rng.integers(1, len(joints))), False))
        yield pv.UnderactuatedSystem(model, unactuated), rng


def oracle(system: pv.UnderactuatedSystem, q, v, a_a):
    """a_u = −M_uu⁻¹ (M_ua a_a + nle_u) and E_u = ½ v_uᵀ M_uu v_u + U(q) − U(q_a, q_u⁰), from
    the full M and nle (a data of its own)."""
    m = system.model
    d = m.createData()
    M = pin.crba(m, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(m, d, q, v)
    a, u = system.idx_a, system.idx_u
    a_u = -np.linalg.solve(M[np.ix_(u, u)], M[np.ix_(u, a)] @ a_a + nle[u])
    rest = system.rest_configuration(q)
    U = pin.computePotentialEnergy(m, d, q) - pin.computePotentialEnergy(m, d, rest)
    return a_u, 0.5 * v[u] @ M[np.ix_(u, u)] @ v[u] + U


@pytest.mark.parametrize("seed", [0, 1])
def test_one_aba_gives_eq_7_and_the_energy_on_random_chains(seed):
    checked = 0
    for system, rng in systems(seed):
        held = HeldDynamics(system)
        for _ in range(4):
            q = random_configuration(system.model, rng, 1.0)
            v = rng.uniform(-2.0, 2.0, system.nv)
            a_a = rng.uniform(-3.0, 3.0, system.n_a)
            a_u, E = oracle(system, q, v, a_a)
            held.hold(a_a)
            acc = held.acceleration(q, v)
            scale = max(1.0, float(np.max(np.abs(a_u))))
            assert np.max(np.abs(acc[system.su] - a_u)) <= 1e-10 * scale
            assert np.max(np.abs(acc[system.sa] - a_a)) <= 1e-10 * max(1.0, np.max(np.abs(a_a)))
            assert abs(held.energy(q, v) - E) <= 1e-10 * max(1.0, abs(E))
            checked += 1
    assert checked == 48


def test_gravity_acts_at_rest():
    """A pendulum held sideways and at rest falls: the huge armature does not hide gravity
    (a pitfall of other ABA paths)."""
    urdf = (
        '<robot name="p"><link name="base"/>'
        + joint("cart", "prismatic", "base", "cart_link", axis="1 0 0")
        + f'<link name="cart_link">{inertial(2.0)}</link>'
        + joint("pendulum", "revolute", "cart_link", "pole", axis="0 1 0")
        + f'<link name="pole">{inertial(0.5, "0 0 -0.4", 0.01)}</link></robot>'
    )
    system = pv.UnderactuatedSystem(pin.buildModelFromXML(urdf), ["pendulum"])
    held = HeldDynamics(system)
    held.hold(np.zeros(1))
    q, v = np.array([0.0, 0.5]), np.zeros(2)
    acc = held.acceleration(q, v)
    expected, _ = oracle(system, q, v, np.zeros(1))
    assert abs(acc[system.su][0]) > 1.0  # about −g sin(0.5) m l / (I + m l²)
    assert acc[system.su] == pytest.approx(expected, rel=1e-12)


def test_the_valve_kernels_energy_with_armature_after_a_continuous_joint():
    """Modes "paper" and "none" take E_u without the CRBA: right with armature too."""
    from powervalve.valve.kernel import Evaluator

    for system, rng in systems(1):
        ev = Evaluator(system)
        q = random_configuration(system.model, rng, 1.0)
        v = rng.uniform(-2.0, 2.0, system.nv)
        a_a = rng.uniform(-3.0, 3.0, system.n_a)
        _, E = oracle(system, q, v, a_a)
        assert ev.energy_power(q, v, a_a).E == pytest.approx(E, rel=1e-10, abs=1e-10)
        assert ev.evaluate(q, v, a_a).E == pytest.approx(E, rel=1e-10, abs=1e-10)


def _rk4_error(system, held, q, v, h, integrate, lie=None):
    """The difference (in the tangent space) between one RK4 step of h and 32 steps of h/32:
    the one step's local error, to a part in 32⁴."""
    from powervalve.model.integrate import rk4_step

    m, accel = system.model, held.acceleration
    q1, v1 = rk4_step(m, q, v, h, accel, accel(q, v), integrate, lie)
    qf, vf = q, v
    for _ in range(32):
        qf, vf = rk4_step(m, qf, vf, h / 32, accel, accel(qf, vf), integrate, lie)
    return max(np.max(np.abs(pin.difference(m, qf, q1))), np.max(np.abs(vf - v1)))


#: One RK4 step's local error below which the order test leaves a chain out [rad, m, /s].
MEASURABLE_ERROR = 1e-9


def test_rk4_steps_are_of_fourth_order_on_random_chains():
    """Halving the step divides the local error by about 2⁵ = 32 (a wrong coefficient of the
    tableau leaves order 2 or less: 8), on fixed chains of revolute, prismatic and
    continuous joints and on floating ones with the Lie correction (the simulator's fine
    grid), through plain addition and pin.integrate alike (the two forms agree to the
    rounding). Without the correction (the braking lookahead's rollouts) a floating chain's
    step is of second order in the base's configuration: the error falls by about 2³ = 8."""
    from powervalve.model.integrate import integrator, lie_correction, rk4_step

    ratios: dict[str, list[float]] = {"fixed": [], "floating": [], "uncorrected": []}
    for system, rng in itertools.chain(systems(2), systems(3)):
        held = HeldDynamics(system)
        held.hold(rng.uniform(-3.0, 3.0, system.n_a))
        q = random_configuration(system.model, rng, 1.0)
        v = rng.uniform(-1.0, 1.0, system.nv)
        integrate, lie = integrator(system.model), lie_correction(system.model)
        forms = (("fixed", None),) if lie is None else (("floating", lie), ("uncorrected", None))
        errors = [
            [_rk4_error(system, held, q, v, h, integrate, form) for h in (0.02, 0.01)]
            for _, form in forms
        ]
        # the order shows where the step's error stands above the rounding of its 32-step
        # reference (about 1e-12): a chain that barely moves measures the rounding instead
        if min(e1 for e1, _ in errors) < MEASURABLE_ERROR:
            continue
        for (key, _), (e1, e2) in zip(forms, errors, strict=True):
            ratios[key].append(e1 / e2)
        if integrate is not pin.integrate:
            k1 = held.acceleration(q, v)
            added = rk4_step(system.model, q, v, 0.02, held.acceleration, k1, integrate)
            general = rk4_step(system.model, q, v, 0.02, held.acceleration, k1, pin.integrate)
            for x, y in zip(added, general, strict=True):
                assert np.max(np.abs(x - y)) <= 1e-13 * max(1.0, np.max(np.abs(y)))
    assert len(ratios["fixed"]) >= 8 and len(ratios["floating"]) >= 4, ratios
    for r in ratios["fixed"] + ratios["floating"]:
        assert 24.0 < r < 42.0, ratios
    for r in ratios["uncorrected"]:
        assert 6.0 < r < 12.0, ratios


def test_the_lie_correction_keeps_a_spinning_free_body_on_its_exact_motion():
    """A free body without gravity, spinning about an axis that is not principal and moving:
    its angular momentum's magnitude and its energy are conserved, and its centre of mass
    moves on a straight line at constant speed (an oracle that needs no integrator). The
    first two follow the body-frame velocities alone, which either form integrates alike;
    the line follows the configuration, which the correction keeps 1000 times closer."""
    from powervalve.model.integrate import integrator, lie_correction, rk4_step

    urdf = (
        '<robot name="body"><link name="b">'
        + inertial(2.0, "0.1 -0.05 0.02", (0.02, 0.05, 0.09))
        + "</link></robot>"
    )
    model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    model.gravity.setZero()
    data = model.createData()
    tau = np.zeros(6)

    def accel(q, v):
        return pin.aba(model, data, q, v, tau)

    def invariants(q, v):
        com = pin.centerOfMass(model, data, q, v)
        L = pin.computeCentroidalMomentum(model, data, q, v).angular
        return com.copy(), float(np.linalg.norm(L)), pin.computeKineticEnergy(model, data, q, v)

    q0 = pin.neutral(model)
    v0 = np.array([0.3, -0.2, 0.1, 2.0, -3.0, 4.0])
    c0, L0, T0 = invariants(q0, v0)
    pin.centerOfMass(model, data, q0, v0)  # the centre of mass's velocity, in data.vcom
    vcom = data.vcom[0].copy()
    h, n = 0.01, 200
    drift = {}
    for name, lie in (("corrected", lie_correction(model)), ("plain", None)):
        q, v = q0, v0
        for _ in range(n):
            q, v = rk4_step(model, q, v, h, accel, accel(q, v), integrator(model), lie)
        c, L, T = invariants(q, v)
        drift[name] = (
            np.max(np.abs(c - (c0 + vcom * h * n))),
            abs(L - L0) / L0,
            abs(T - T0) / T0,
        )
    for name in drift:
        assert drift[name][1] < 1e-6 and drift[name][2] < 1e-6, drift
    assert drift["corrected"][0] < 1e-6 and drift["corrected"][0] < 1e-2 * drift["plain"][0], drift


@pytest.mark.parametrize("kind", ["spherical", "planar"])
def test_the_lie_correction_makes_spherical_and_planar_joints_of_fourth_order(kind):
    """A spherical (SO(3)) or planar (SE(2)) joint under a revolute one, in gravity, its
    body off the joint's axes: the corrected step is of fourth order, the plain one not."""
    from powervalve.model.integrate import integrator, lie_correction

    model = pin.Model()
    inertia = pin.Inertia(1.2, np.array([0.1, -0.2, 0.3]), np.diag([0.02, 0.05, 0.08]))
    shoulder = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "shoulder")
    model.appendBodyToJoint(
        shoulder, pin.Inertia(0.8, np.array([0.0, 0.0, -0.2]), np.eye(3) * 0.01), pin.SE3.Identity()
    )
    joint = pin.JointModelSpherical() if kind == "spherical" else pin.JointModelPlanar()
    placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.4]))
    passive = model.addJoint(shoulder, joint, placement, "passive")
    model.appendBodyToJoint(passive, inertia, pin.SE3.Identity())
    system = pv.UnderactuatedSystem(model, ["passive"])
    held = HeldDynamics(system)
    held.hold(np.array([1.5]))
    rng = np.random.default_rng(3)
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
    v = rng.uniform(-2.0, 2.0, model.nv)
    lie = lie_correction(model)
    assert lie is not None
    ratio = {}
    for name, form in (("corrected", lie), ("plain", None)):
        e1, e2 = (_rk4_error(system, held, q, v, h, integrator(model), form) for h in (0.02, 0.01))
        ratio[name] = e1 / e2
    assert 24.0 < ratio["corrected"] < 42.0 and ratio["plain"] < 16.0, ratio
