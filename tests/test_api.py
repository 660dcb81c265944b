"""The public API: every name in __all__ exists; the DESIGN §5 contract names are there."""

from __future__ import annotations

import powervalve as pv


def test_all_names_exist():
    missing = [n for n in pv.__all__ if not hasattr(pv, n)]
    assert missing == []


def test_contract_names():
    for name in (
        "UnderactuatedSystem",
        "PowerValve",
        "load_scenario",
        "simulate",
        "PowerValveError",
    ):
        assert name in pv.__all__
    fields = set(pv.ValveOutput._fields)
    assert {"acceleration", "beta", "power", "power_limit", "energy", "active"} <= fields


def test_every_error_is_a_powervalve_error():
    errors = [getattr(pv, n) for n in pv.__all__ if n.endswith("Error")]
    assert errors and all(issubclass(e, pv.PowerValveError) for e in errors)


def test_system_names_in_model_order(crane):
    assert crane.actuated == ("slew", "trolley")
    assert crane.unactuated == ("swing_radial", "swing_tangential")
    assert crane.coordinate_names("q") == ["slew", "trolley", "swing_radial", "swing_tangential"]


def test_trajectory_repr_is_compact(paper_runs):
    text = repr(paper_runs["predictive"])
    assert (
        len(text) < 300 and "4000 samples" in text and "peak E_u" in text and "array(" not in text
    )
