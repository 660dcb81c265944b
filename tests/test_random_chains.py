"""Property: on random serial chains, the default valve never produces a non-finite value,
and never exceeds the bound on the fine grid by more than 1e-3 relative without reporting
CANNOT_HOLD (or UNRESOLVED) at that sample.

Examples: POWERVALVE_HYPOTHESIS_EXAMPLES (default 25); e.g. 500 for a long run.
POWERVALVE_HYPOTHESIS_MODE=paper (or none) runs the same property on another mode, to see
it fail. POWERVALVE_HYPOTHESIS_LOG=FILE appends every chain that exceeded, as JSON lines.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import powervalve as pv

from .conftest import inertial, joint

EXAMPLES = int(os.environ.get("POWERVALVE_HYPOTHESIS_EXAMPLES", "25"))
AXES = ["1 0 0", "0 1 0", "0 0 1", "0.6 0.8 0", "0 0.6 0.8", "0.8 0 -0.6"]


@st.composite
def chains(draw):
    n = draw(st.integers(2, 4))
    kinds = [draw(st.sampled_from(["revolute", "prismatic"])) for _ in range(n)]
    links = ['<link name="l0"/>']
    joints = []
    for i, kind in enumerate(kinds):
        axis = draw(st.sampled_from(AXES))
        length = draw(st.floats(0.1, 0.6))
        mass = draw(st.floats(0.2, 3.0))
        ox = draw(st.floats(-0.3, 0.3))
        joints.append(
            joint(
                f"j{i}",
                kind,
                f"l{i}",
                f"l{i + 1}",
                axis=axis,
                xyz=f"{ox:.3f} 0 {-length if i else 0:.3f}",
            )
        )
        inert = draw(st.floats(1e-3, 5e-2))
        links.append(
            f'<link name="l{i + 1}">{inertial(mass, f"0 0 {-length:.3f}", (inert, inert * 1.2, inert * 0.8))}</link>'
        )
    urdf = '<robot name="random">' + "".join(links) + "".join(joints) + "</robot>"
    # Unactuated joints are revolute: a passive slider with gravity along it falls forever
    # (no equilibrium, E_u unbounded below), which no valve can or should bound.
    revolute = [i for i, k in enumerate(kinds) if k == "revolute"]
    assume(revolute and len(revolute) < n or len(revolute) >= 2)
    unact = draw(
        st.lists(
            st.sampled_from(revolute), min_size=1, max_size=min(len(revolute), n - 1), unique=True
        )
    )
    targets = {f"j{i}": draw(st.floats(-1.5, 1.5)) for i in range(n) if i not in unact}
    kp = draw(st.floats(2.0, 8.0))
    kd = draw(st.floats(1.5, 5.0))
    limit = 10 ** draw(st.floats(-4, -1.5))
    dt = draw(st.sampled_from([0.005, 0.01]))
    return urdf, [f"j{i}" for i in sorted(unact)], targets, kp, kd, limit, dt


@pytest.mark.slow
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(chains())
def test_default_valve_holds_or_reports_on_random_chains(chain):
    urdf, unactuated, targets, kp, kd, limit, dt = chain
    model = pv.urdf.build_model(urdf)
    try:
        system = pv.UnderactuatedSystem(model, unactuated)
    except pv.SingularInertiaError:
        assume(False)  # e.g. a massless subtree for this choice of axes
    valve = pv.PowerValve(
        system, energy_limit=limit, dt=dt, mode=os.environ.get("POWERVALVE_HYPOTHESIS_MODE")
    )
    ref = pv.PDReference(system, [(0.0, targets)], kp=kp, kd=kd)
    tr = pv.rollout(valve, ref, system.neutral(), duration=2.5, substeps=4)
    for arr in (tr.q, tr.v, tr.a, tr.energy, tr.energy_peak, tr.power, tr.beta):
        assert np.all(np.isfinite(arr))
    separable = valve.kernel.gravity_separates
    silent = unreported_excursions(tr.energy_peak, tr.status, limit)
    over = tr.energy_peak > limit * (1 + 1e-3) + 1e-12
    event(
        f"separable={separable}, active={tr.active.any()}, exceeded={over.any()}, silent={silent.size > 0}"
    )
    # Never silently: every excursion over the bound on the fine grid starts at a sample
    # where the valve reported CANNOT_HOLD or UNRESOLVED. (It does exceed on a few chains:
    # stiff ones, where a sample moves E_u by more than the limit, and ones where the
    # brake the ball allows shrinks faster than the braking lookahead assumed; README,
    # "Known limits".)
    assert silent.size == 0, (tr.peak_ratio, silent[:5], np.unique(tr.status))
    if over.any() and os.environ.get("POWERVALVE_HYPOTHESIS_LOG"):  # for diagnosis
        with open(os.environ["POWERVALVE_HYPOTHESIS_LOG"], "a") as f:
            f.write(
                json.dumps([urdf, unactuated, targets, kp, kd, limit, dt, float(tr.peak_ratio)])
                + "\n"
            )


def unreported_excursions(
    peak: np.ndarray, status: np.ndarray, limit: float, tol: float = 1e-3
) -> np.ndarray:
    """First samples of the runs of samples whose fine-grid peak exceeds limit (1 + tol)
    without a CANNOT_HOLD or UNRESOLVED report at the run's first sample."""
    over = peak > limit * (1 + tol) + 1e-12
    starts = np.nonzero(over & ~np.concatenate(([False], over[:-1])))[0]
    reported = (status[starts] == pv.ValveStatus.CANNOT_HOLD) | (
        status[starts] == pv.ValveStatus.UNRESOLVED
    )
    return starts[~reported]


def test_the_excursion_check_can_fail():
    """The property's check flags an excess that was not reported, and passes a reported one."""
    peak = np.array([0.5, 1.2, 1.3, 0.9, 1.5])
    status = np.array([0, 2, 1, 0, 0], dtype=np.int8)
    np.testing.assert_array_equal(unreported_excursions(peak, status, 1.0), [4])
    status[4] = pv.ValveStatus.UNRESOLVED
    assert unreported_excursions(peak, status, 1.0).size == 0
