"""M, C·v and g against Lagrangians derived here in sympy (independent of Pinocchio)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

import powervalve as pv

from .conftest import CRANE_UNACTUATED, CRANE_URDF, cart_pendulum_urdf, write

G = 9.81


def lagrangian_terms(T: sp.Expr, V: sp.Expr, q: list[sp.Symbol], dq: list[sp.Symbol]):
    """M(q), C(q, q̇) q̇ and g(q) of the Lagrangian T − V, as numeric functions."""
    n = len(q)
    M = sp.Matrix(n, n, lambda i, j: sp.diff(T, dq[i], dq[j]))
    # d/dt ∂T/∂q̇ = M q̈ + Σ_k ∂(M q̇)/∂q_k q̇_k ; the rest of Lagrange's equation is − ∂T/∂q
    Mdq = M * sp.Matrix(dq)
    Cv = sp.Matrix(
        [sum(sp.diff(Mdq[i], q[k]) * dq[k] for k in range(n)) - sp.diff(T, q[i]) for i in range(n)]
    )
    g = sp.Matrix([sp.diff(V, qi) for qi in q])
    args = (q, dq)
    return (
        sp.lambdify(args, M, "numpy"),
        sp.lambdify(args, Cv, "numpy"),
        sp.lambdify([q], g, "numpy"),
    )


def crane_oracle():
    """Tower crane of Sun et al.: q = [alpha, eta, delta_eta, delta_alpha] (Pinocchio's order).

    Trolley (M_t) at eta along the jib; jib inertia I about z; point payload m on a massless
    rope of length l: in the jib frame at (eta + l S1 C2, l S2, -l C1 C2).
    """
    al, eta, d1, d2 = q = list(sp.symbols("alpha eta d1 d2"))
    dq = list(sp.symbols("dalpha deta dd1 dd2"))
    t = sp.symbols("t")
    Mt, m, I, l = 7, 1, sp.Rational(68, 10), sp.Rational(1, 2)
    sub = {qi: sp.Function(f"f{i}")(t) for i, qi in enumerate(q)}
    x_jib = sp.Matrix(
        [eta + l * sp.sin(d1) * sp.cos(d2), l * sp.sin(d2), -l * sp.cos(d1) * sp.cos(d2)]
    )
    Rz = sp.Matrix([[sp.cos(al), -sp.sin(al), 0], [sp.sin(al), sp.cos(al), 0], [0, 0, 1]])
    p = Rz * x_jib
    pt = Rz * sp.Matrix([eta, 0, 0])

    def vel(x):
        xt = x.subs(sub)
        back = {sp.diff(f, t): dqi for f, dqi in zip(sub.values(), dq, strict=True)}
        back.update({f: qi for qi, f in sub.items()})
        return sp.diff(xt, t).subs(back)

    vp, vt = vel(p), vel(pt)
    T = sp.Rational(1, 2) * (I * dq[0] ** 2 + Mt * (vt.T * vt)[0] + m * (vp.T * vp)[0])
    V = m * G * p[2]
    return lagrangian_terms(T, V, q, dq)


def cart_pendulum_oracle(cart_mass, mass, lc, inertia):
    """Cart x (mass Mc) and a pendulum angle th about +y; COM at lc below the pivot.

    A rotation th about +y moves (0, 0, -lc) to (-lc sin th, 0, -lc cos th).
    """
    x, th = q = list(sp.symbols("x th"))
    dx, dth = dq = list(sp.symbols("dx dth"))
    vx = dx - lc * sp.cos(th) * dth
    vz = lc * sp.sin(th) * dth
    T = sp.Rational(1, 2) * (cart_mass * dx**2 + mass * (vx**2 + vz**2) + inertia * dth**2)
    V = mass * G * (-lc * sp.cos(th))
    return lagrangian_terms(T, V, q, dq)


def _check(system, oracle, q_of, rng, n=25, dummy_tol=0.0):
    Mf, Cvf, gf = oracle
    for _ in range(n):
        qs = rng.uniform(-1.2, 1.2, len(system.joint_names))
        dqs = rng.uniform(-2, 2, len(system.joint_names))
        q = q_of(qs)
        dyn = system.dynamics(q, dqs)
        M = pin.crba(system.model, system.data, q)
        C = pin.computeCoriolisMatrix(system.model, system.data, q, dqs)
        g = pin.computeGeneralizedGravity(system.model, system.data, q)
        M_ref = np.array(Mf(qs, dqs), dtype=float)
        Cv_ref = np.array(Cvf(qs, dqs), dtype=float).ravel()
        g_ref = np.array(gf(qs), dtype=float).ravel()
        scale = np.max(np.abs(M_ref))
        np.testing.assert_allclose(M, M_ref, rtol=0, atol=1e-9 * scale + dummy_tol)
        np.testing.assert_allclose(
            C @ dqs, Cv_ref, rtol=0, atol=1e-9 * max(1, np.max(np.abs(Cv_ref))) + 10 * dummy_tol
        )
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-9 * max(1, np.max(np.abs(g_ref))))
        # the partitioned blocks are the same matrices, cut by joint name
        a, u = system.idx_a, system.idx_u
        np.testing.assert_allclose(dyn.M_ua, M_ref[np.ix_(u, a)], atol=1e-9 * scale + dummy_tol)
        np.testing.assert_allclose(dyn.nle_u, (Cv_ref + g_ref)[u], atol=1e-8 + 10 * dummy_tol)


def test_tower_crane_matches_sympy_lagrangian():
    system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, CRANE_UNACTUATED, gravity=[0, 0, -G])
    assert system.actuated == ("slew", "trolley")
    # The URDF's dummy links carry 1e-12 kg m² moments (documented in the file): allow them.
    _check(system, crane_oracle(), lambda qs: qs, np.random.default_rng(0), dummy_tol=1e-11)


@pytest.mark.parametrize("kind", ["revolute", "continuous"])
def test_cart_pendulum_matches_sympy_lagrangian(tmp_path, kind):
    params = dict(cart_mass=2.0, mass=0.7, lc=0.4, inertia=0.02)
    system = pv.UnderactuatedSystem.from_urdf(
        write(tmp_path, cart_pendulum_urdf(kind=kind, **params)), ["pendulum"], gravity=[0, 0, -G]
    )
    if kind == "continuous":
        assert (system.nq, system.nv) == (3, 2)
        q_of = lambda qs: np.array([qs[0], np.cos(qs[1]), np.sin(qs[1])])  # noqa: E731
    else:
        q_of = lambda qs: qs  # noqa: E731
    _check(system, cart_pendulum_oracle(**params), q_of, np.random.default_rng(1))


def test_crane_energy_matches_closed_form(crane):
    """E_u = ½ m l² (C2² δ̇η² + δ̇α²) + m g l (1 − C1 C2), derived by hand for the crane."""
    rng = np.random.default_rng(2)
    m, l = 1.0, 0.5
    for _ in range(20):
        q = rng.uniform(-1, 1, 4)
        v = rng.uniform(-2, 2, 4)
        c1, c2 = np.cos(q[2]), np.cos(q[3])
        expected = 0.5 * m * l**2 * (c2**2 * v[2] ** 2 + v[3] ** 2) + m * G * l * (1 - c1 * c2)
        assert crane.energy(q, v) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def hoisting_crane_oracle():
    """The crane with a hoist: the rope length is l = 0.5 + h, h the last joint (Pinocchio's
    order: alpha, eta, delta_eta, delta_alpha, h)."""
    al, eta, d1, d2, h = q = list(sp.symbols("alpha eta d1 d2 h"))
    dq = list(sp.symbols("dalpha deta dd1 dd2 dh"))
    t = sp.symbols("t")
    Mt, m, I = 7, 1, sp.Rational(68, 10)
    l = sp.Rational(1, 2) + h
    sub = {qi: sp.Function(f"f{i}")(t) for i, qi in enumerate(q)}
    x_jib = sp.Matrix(
        [eta + l * sp.sin(d1) * sp.cos(d2), l * sp.sin(d2), -l * sp.cos(d1) * sp.cos(d2)]
    )
    Rz = sp.Matrix([[sp.cos(al), -sp.sin(al), 0], [sp.sin(al), sp.cos(al), 0], [0, 0, 1]])
    p, pt = Rz * x_jib, Rz * sp.Matrix([eta, 0, 0])

    def vel(x):
        back = {sp.diff(f, t): dqi for f, dqi in zip(sub.values(), dq, strict=True)}
        back.update({f: qi for qi, f in sub.items()})
        return sp.diff(x.subs(sub), t).subs(back)

    vp, vt = vel(p), vel(pt)
    T = sp.Rational(1, 2) * (I * dq[0] ** 2 + Mt * (vt.T * vt)[0] + m * (vp.T * vp)[0])
    return lagrangian_terms(T, m * G * p[2], q, dq)


def test_hoisting_crane_matches_sympy_lagrangian():
    from .conftest import ROOT

    system = pv.UnderactuatedSystem.from_urdf(
        ROOT / "urdf" / "hoisting_tower_crane.urdf", CRANE_UNACTUATED, gravity=[0, 0, -G]
    )
    assert system.actuated == ("slew", "trolley", "hoist")
    assert not system.gravity_separates  # the hoist's potential couples q_a and q_u
    _check(
        system, hoisting_crane_oracle(), lambda qs: qs, np.random.default_rng(1), dummy_tol=1e-11
    )
