"""Bad input gets a clear PowerValveError, with the valid choices in the message."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import powervalve as pv

from .conftest import CRANE_UNACTUATED, CRANE_URDF, cart_pendulum_urdf, inertial, joint, write

CRANE_JOINTS = "slew, trolley, swing_radial, swing_tangential"


def test_unknown_joint_lists_valid_names():
    with pytest.raises(pv.UnknownJointError) as err:
        pv.UnderactuatedSystem.from_urdf(CRANE_URDF, ["swing_x"])
    msg = str(err.value)
    assert "unknown joint 'swing_x'" in msg
    assert f"joints are: {CRANE_JOINTS}" in msg
    assert err.value.joint == "swing_x" and "slew" in err.value.valid


def test_unknown_joint_suggests_the_closest_name():
    with pytest.raises(pv.UnknownJointError, match="did you mean 'swing_radial'"):
        pv.UnderactuatedSystem.from_urdf(CRANE_URDF, ["swing_radail", "swing_tangential"])


def test_fixed_joint_cannot_be_unactuated(tmp_path):
    urdf = (
        '<robot name="r"><link name="base"/>'
        + joint("slide", "prismatic", "base", "cart", axis="1 0 0")
        + f'<link name="cart">{inertial(1.0)}</link>'
        + joint("bolt", "fixed", "cart", "plate")
        + f'<link name="plate">{inertial(0.2)}</link>'
        + joint("swing", "revolute", "plate", "bob", axis="0 1 0", effort=0)
        + f'<link name="bob">{inertial(0.5, "0 0 -0.3")}</link></robot>'
    )
    with pytest.raises(pv.FixedJointError) as err:
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), ["bolt"])
    assert "joint 'bolt' is fixed" in str(err.value)
    assert "moving joints are: slide, swing" in str(err.value)


def test_no_joint_or_every_joint_unactuated():
    with pytest.raises(pv.PartitionError, match="no joint is unactuated"):
        pv.UnderactuatedSystem.from_urdf(CRANE_URDF, [])
    with pytest.raises(pv.PartitionError, match="every joint is unactuated"):
        pv.UnderactuatedSystem.from_urdf(
            CRANE_URDF, ["slew", "trolley", "swing_radial", "swing_tangential"]
        )


def test_massless_subtree_names_the_joint(tmp_path):
    urdf = (
        '<robot name="r"><link name="base"/>'
        + joint("slide", "prismatic", "base", "cart", axis="1 0 0")
        + f'<link name="cart">{inertial(1.0)}</link>'
        + joint("flap", "revolute", "cart", "ghost", axis="0 1 0", effort=0)
        + '<link name="ghost"/></robot>'
    )
    with pytest.raises(pv.SingularInertiaError) as err:
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), ["flap"])
    assert err.value.joints == ("flap",) and "flap" in str(err.value)


def test_missing_and_malformed_urdf(tmp_path):
    with pytest.raises(pv.URDFError, match="not found"):
        pv.UnderactuatedSystem.from_urdf(tmp_path / "nope.urdf", ["a"])
    with pytest.raises(pv.URDFError, match="not well-formed XML"):
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, "<robot><link name='a'>"), ["a"])
    broken = (
        '<robot name="r"><link name="a"/>'
        + joint("j", "revolute", "a", "missing_link")
        + "</robot>"
    )
    with pytest.raises(pv.URDFError, match=r"child link \[missing_link\]"):
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, broken, "b.urdf"), ["j"])


def test_mimic_joints_are_refused(tmp_path):
    urdf = cart_pendulum_urdf().replace(
        "</robot>",
        joint("twin", "revolute", "pole", "twin_link", axis="0 1 0").replace(
            "</joint>", '<mimic joint="pendulum" multiplier="1"/></joint>'
        )
        + f'<link name="twin_link">{inertial(0.1, "0 0 -0.1")}</link></robot>',
    )
    with pytest.raises(pv.MimicJointError, match="twin"):
        pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), ["pendulum"])


def test_paper_mode_refuses_non_square_coupling(tmp_path):
    """A passive elbow between two actuated joints: M_ua is 1 x 2, eq. (10) cannot invert it."""
    urdf = (
        '<robot name="arm"><link name="base"/>'
        + joint("shoulder", "revolute", "base", "l1")
        + f'<link name="l1">{inertial(1.0, "0.2 0 0")}</link>'
        + joint("elbow", "revolute", "l1", "l2", xyz="0.4 0 0", effort=0)
        + f'<link name="l2">{inertial(1.0, "0.2 0 0")}</link>'
        + joint("wrist", "revolute", "l2", "l3", xyz="0.4 0 0")
        + f'<link name="l3">{inertial(0.5, "0.1 0 0")}</link></robot>'
    )
    s = pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), ["elbow"])
    with pytest.raises(pv.ValveModeError, match=r"M_ua of shape \(1, 2\)"):
        pv.PowerValve(s, energy_limit=0.1, dt=0.005, mode="paper")
    pv.PowerValve(s, energy_limit=0.1, dt=0.005)  # the default mode takes it


@pytest.mark.parametrize(
    "limit, dt",
    [
        (0.0, 0.005),
        (-1.0, 0.005),
        (0.1, 0.0),
        (0.1, -0.01),
        (float("nan"), 0.005),
        (0.1, float("inf")),
    ],
)
def test_valve_rejects_bad_limits(crane, limit, dt):
    with pytest.raises(pv.ConfigurationError, match="must be positive and finite"):
        pv.PowerValve(crane, energy_limit=limit, dt=dt)


def test_unknown_mode(crane):
    with pytest.raises(pv.ValveModeError, match="did you mean 'paper'"):
        pv.PowerValve(crane, 0.1, 0.005, mode="papr")


def test_filter_checks_shapes_and_finiteness(crane):
    valve = pv.PowerValve(crane, 0.025, 0.005)
    q, v = crane.neutral(), np.zeros(4)
    with pytest.raises(pv.ShapeError, match=r"a_ref must have shape \(2,\), got \(3,\)"):
        valve.filter(q, v, np.zeros(3))
    with pytest.raises(pv.ShapeError, match=r"q must have shape \(4,\), got \(2,\)"):
        valve.filter(np.zeros(2), v, np.zeros(2))
    with pytest.raises(pv.NonFiniteError):
        valve.filter(q, v, np.array([np.nan, 0.0]))
    with pytest.raises(pv.NonFiniteError):
        valve.filter(q, np.array([0, np.inf, 0, 0]), np.zeros(2))


@pytest.mark.parametrize("mode", ["predictive", "paper", "none"])
def test_a_diverged_state_is_named_as_such(crane, mode):
    """A finite state so large that the valve's power overflows a float (a run that has
    diverged) is a NonFiniteError that says so, not a bug report."""
    valve = pv.PowerValve(crane, 0.025, 0.005, mode=mode)
    q = np.array([2.7e40, -5.2e40, -1.4e59, 4.0e58])
    v = np.array([6.8e108, -3.0e102, 1.6e121, 2.7e121])
    with pytest.raises(pv.NonFiniteError, match=r"the state has diverged \(max .* = 2.7e\+121\)"):
        valve.filter(q, v, np.array([-2.0e109, 9.1e102]))


def test_paper_mode_survives_singular_coupling(crane):
    """At eta = 0 with the payload hanging still, det M_ua = 0: eq. (10) cannot invert it.
    The paper mode must stay finite and report it."""
    valve = pv.PowerValve(crane, energy_limit=0.025, dt=0.005, mode="paper")
    # payload above the slew axis: eta + l sin(delta_eta) cos(delta_alpha) = 0
    q = crane.configuration({"trolley": -0.5 * np.sin(0.1), "swing_radial": 0.1})
    v = np.array([0.3, 0.0, 0.2, 0.0])
    dyn = crane.dynamics(q, v)
    assert abs(np.linalg.det(dyn.M_ua)) < 1e-12
    out = valve.filter(q, v, np.array([2.0, 3.0]))
    assert out.active and np.all(np.isfinite(out.acceleration))
    assert out.status is pv.ValveStatus.SINGULAR_COUPLING and "singular" in out.reason


def test_user_model_is_not_modified():
    model = pin.buildModelFromUrdf(str(CRANE_URDF))
    before = np.array(model.gravity.linear)
    s = pv.UnderactuatedSystem(model, CRANE_UNACTUATED, gravity=[0, 0, -1.62])
    np.testing.assert_array_equal(model.gravity.linear, before)
    np.testing.assert_allclose(s.gravity, [0, 0, -1.62])


def test_continuous_joint_shape_error_says_cos_sin(tmp_path):
    system = pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])
    with pytest.raises(pv.ShapeError) as err:
        pv.PowerValve(system, 1.0, 0.005).filter(np.zeros(2), np.zeros(2), np.zeros(1))
    msg = str(err.value)
    assert "q must have shape (3,), got (2,)" in msg
    assert "pendulum (2 numbers for 1 velocity)" in msg and "(cos, sin)" in msg
    assert "system.configuration(" in msg


@pytest.mark.parametrize("chain", ["crane", "pendubot"])
def test_non_finite_input_raises_before_numpy_warns(chain, crane):
    """NaN or infinity in q, v or a_ref: NonFiniteError in every mode (a NaN q on the
    pendubot reached the braking lookahead and raised ValueError), and no RuntimeWarning
    on the way."""
    import warnings

    from .conftest import ROOT

    system = (
        crane
        if chain == "crane"
        else pv.load_scenario(ROOT / "examples/battery/pendubot.toml").system()
    )
    q0, v0, a0 = system.neutral(), np.full(system.nv, 0.1), np.full(system.n_a, 0.2)
    modes = ("predictive", "paper", "none") if system.n_a == system.n_u else ("predictive", "none")
    for mode in modes:
        valve = pv.PowerValve(system, 0.025, 0.005, mode=mode)
        for bad in (np.nan, np.inf, -np.inf):
            for which, x in (("q", q0), ("v", v0), ("a", a0)):
                for i in range(x.size):
                    args = {"q": q0.copy(), "v": v0.copy(), "a": a0.copy()}
                    args[which][i] = bad
                    with warnings.catch_warnings():
                        warnings.simplefilter("error", RuntimeWarning)
                        with pytest.raises(pv.NonFiniteError):
                            valve.filter(args["q"], args["v"], args["a"])
