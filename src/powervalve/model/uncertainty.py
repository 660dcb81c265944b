"""Parameter uncertainty: a box of link parameters, and the plants inside it (docs/design.md §8).

Per link, a range of mass [kg], a range of scale on its centre-of-mass offset (in the link's
own frame: for a point payload on a rope, the rope length) and optionally a range of scale on
its rotational inertia about the centre of mass:

    box = ParameterBox.from_mapping({"payload": {"mass": (0.5, 1.5), "com_scale": (0.8, 1.2)}})
    plant = perturbed_system(system, box.center())

Why the box's vertices bound E_u: at a given state, a link's kinetic energy is
½ m |v_o + ω × s c|² + ½ k ωᵀ I_c ω and its potential m gᵀ(p_o + R s c), for mass m, offset
scale s and inertia scale k. Both are linear in m and k and convex in s, so E_u (a sum over
links, each term in its own link's parameters) is largest at a vertex of the box.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, did_you_mean

if TYPE_CHECKING:
    from .system import UnderactuatedSystem

#: The parameters a link's range may give, and what each is.
PARAMETERS = {
    "mass": "mass [kg]",
    "com_scale": "factor on the centre-of-mass offset",
    "inertia_scale": "factor on the rotational inertia about the centre of mass",
}

#: One plant's parameters: {link: {parameter: value}}.
Parameters = dict[str, dict[str, float]]


class UncertaintyError(ConfigurationError):
    """An uncertainty box names an unknown link or parameter, or gives a bad range."""


@dataclass(frozen=True)
class ParameterBox:
    """Ranges of link parameters: ``ranges[link][parameter] = (low, high)``."""

    ranges: Mapping[str, Mapping[str, tuple[float, float]]]

    @classmethod
    def from_mapping(cls, spec: Mapping[str, Any] | ParameterBox) -> ParameterBox:
        """From ``{link: {"mass": (lo, hi), "com_scale": (lo, hi), "inertia_scale": (lo, hi)}}``.

        Raises:
            UncertaintyError: An unknown parameter, a range that is not two finite numbers
                with low ≤ high, a mass ≤ 0 or a scale ≤ 0.
        """
        if isinstance(spec, ParameterBox):
            return spec
        if not isinstance(spec, Mapping) or not spec:
            raise UncertaintyError(
                "uncertainty must be a non-empty table {link: {parameter: [low, high]}}",
                "uncertainty",
                spec,
            )
        ranges: dict[str, dict[str, tuple[float, float]]] = {}
        for link, table in spec.items():
            if not isinstance(table, Mapping) or not table:
                raise UncertaintyError(
                    f"uncertainty of link '{link}' must be a non-empty table of "
                    f"[low, high] ranges ({', '.join(PARAMETERS)})",
                    f"uncertainty.{link}",
                    table,
                )
            ranges[str(link)] = {
                str(k): _range(f"uncertainty.{link}.{k}", k, r) for k, r in table.items()
            }
        return cls(ranges)

    @property
    def names(self) -> list[tuple[str, str]]:
        """(link, parameter) of every range, in order."""
        return [(link, p) for link, table in self.ranges.items() for p in table]

    def _point(self, values: Any) -> Parameters:
        out: Parameters = {}
        for (link, p), x in zip(self.names, values, strict=True):
            out.setdefault(link, {})[p] = float(x)
        return out

    def vertices(self) -> list[Parameters]:
        """The 2^k corners (k ranges; a range of zero width counts once)."""
        sides = [sorted({lo, hi}) for link, p in self.names for lo, hi in [self.ranges[link][p]]]
        return [self._point(c) for c in itertools.product(*sides)]

    def center(self) -> Parameters:
        return self._point(0.5 * (lo + hi) for lo, hi in self._bounds())

    def at(self, fractions: Any) -> Parameters:
        """The point at ``fractions`` in [0, 1] along each range (0: low, 1: high)."""
        f = np.asarray(fractions, dtype=float)
        return self._point(
            lo + x * (hi - lo) for (lo, hi), x in zip(self._bounds(), f, strict=True)
        )

    def widened(self, factor: float) -> ParameterBox:
        """The box ``factor`` times as wide about its centre (kept above zero)."""
        ranges: dict[str, dict[str, tuple[float, float]]] = {}
        for (link, p), (lo, hi) in zip(self.names, self._bounds(), strict=True):
            c, h = 0.5 * (lo + hi), 0.5 * (hi - lo) * factor
            ranges.setdefault(link, {})[p] = (max(c - h, _FLOOR * c), c + h)
        return ParameterBox(ranges)

    def sample(self, rng: np.random.Generator) -> Parameters:
        """A point drawn uniformly from the box."""
        return self._point(rng.uniform(lo, hi) for lo, hi in self._bounds())

    def _bounds(self) -> list[tuple[float, float]]:
        return [self.ranges[link][p] for link, p in self.names]

    def check_contains(self, system: UnderactuatedSystem, key: str = "uncertainty") -> ParameterBox:
        """This box, where it contains the model's own values: each link's mass [kg] as
        the model has it, and a scale of 1. The box is where the plant may lie and the
        model one such plant; the valve and the planner over a box bound its vertex
        models, so a box that leaves the model out (a mass range taken for a scale, say)
        would leave the model's own motion unbounded.

        Raises:
            UncertaintyError: A range that leaves out the model's value (naming it), an
                unknown link or a link fixed to the world.
        """
        for link, p in self.names:
            lo, hi = self.ranges[link][p]
            own = float(_link_inertia(system.model, link)[2].mass) if p == "mass" else 1.0
            if not lo * (1.0 - 1e-9) <= own <= hi * (1.0 + 1e-9):
                raise UncertaintyError(
                    f"{key}.{link}.{p} = [{lo:g}, {hi:g}] leaves out the model's own {own:.6g} "
                    f"({PARAMETERS[p]}): the box must contain the model (a mass is in kg, a "
                    "scale is relative to the model)",
                    f"{key}.{link}.{p}",
                    (lo, hi),
                )
        return self


def contained_box(
    spec: Mapping[str, Any] | ParameterBox | None, system: UnderactuatedSystem,
    key: str = "uncertainty",
) -> ParameterBox | None:  # fmt: skip
    """``spec`` as a box that contains ``system`` (:meth:`ParameterBox.check_contains`;
    ``key`` names it in errors), or None without one."""
    return None if spec is None else ParameterBox.from_mapping(spec).check_contains(system, key)


#: ``widened`` keeps each parameter above this fraction of its centre value.
_FLOOR = 0.05


def _check_name(key: str, name: str) -> None:
    if name not in PARAMETERS:
        raise UncertaintyError(
            f"unknown uncertain parameter '{name}'{did_you_mean(name, PARAMETERS)} in {key}; "
            f"parameters are: {', '.join(PARAMETERS)}",
            key,
            name,
        )


def _range(key: str, name: str, value: Any) -> tuple[float, float]:
    _check_name(key, name)
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        raise UncertaintyError(
            f"{key} must be a range [low, high] of two numbers, got {value!r}", key, value
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi or lo <= 0.0:
        raise UncertaintyError(
            f"{key} must be a range [low, high] with 0 < low ≤ high ({PARAMETERS[name]}), "
            f"got {value!r}",
            key,
            value,
        )
    return lo, hi


def link_names(model: pin.Model) -> list[str]:
    """The links (BODY frames) of a model that move, that is, not fixed to the world."""
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0]


def perturbed_model(model: pin.Model, parameters: Mapping[str, Mapping[str, float]]) -> pin.Model:
    """A copy of ``model`` with the links' parameters changed (see the module doc).

    Raises:
        UncertaintyError: A link that the model does not have, one fixed to the world, or
            an unknown parameter.
    """
    out = pin.Model(model)
    for link, values in parameters.items():
        for name in values:
            _check_name(f"parameters of link '{link}'", name)
        joint, placement, old, own = _link_inertia(out, link)
        I_c = old.inertia.copy()  # about the centre of mass, in the link's frame
        new = pin.Inertia(
            float(values.get("mass", old.mass)),
            np.asarray(old.lever) * float(values.get("com_scale", 1.0)),
            I_c * float(values.get("inertia_scale", 1.0)),
        )
        out.inertias[joint] = out.inertias[joint] - placement.act(old) + placement.act(new)
        if own is not None:  # a merged link keeps its own inertia in its frame
            frame = out.frames[own]
            frame.inertia = new
            out.frames[own] = frame
    return out


def perturbed_system(
    system: UnderactuatedSystem, parameters: Mapping[str, Mapping[str, float]]
) -> UnderactuatedSystem:
    """The system with the links' parameters changed; same joints, rest and gravity."""
    return system.with_model(perturbed_model(system.model, parameters))


def _link_inertia(model: pin.Model, link: str) -> tuple[int, pin.SE3, pin.Inertia, int | None]:
    """(joint, placement of the link in the joint's frame, the link's own inertia in its
    frame, the frame that stores it or None for the joint's own body). A link merged into its joint by fixed joints keeps its inertia in its frame
    (or its fixed joint's); the joint's own body is what the joint carries besides them."""
    ids = [i for i, f in enumerate(model.frames) if f.name == link and f.type == pin.FrameType.BODY]
    if not ids:
        names = link_names(model)
        raise UncertaintyError(
            f"unknown link '{link}' in uncertainty{did_you_mean(link, names)}; links are: "
            f"{', '.join(names)}",
            "uncertainty",
            link,
        )
    f = model.frames[ids[0]]
    joint = int(f.parentJoint)
    if joint == 0:
        raise UncertaintyError(
            f"link '{link}' is fixed to the world: its parameters do not change the dynamics",
            "uncertainty",
            link,
        )
    own = _own_frame(model, ids[0])
    if own is not None:
        g = model.frames[own]
        return joint, g.placement, g.inertia, own
    carried = model.inertias[joint]
    for i, g in enumerate(model.frames):
        if g.parentJoint == joint and i != ids[0] and _has_inertia(g.inertia):
            carried = carried - g.placement.act(g.inertia)
    return joint, pin.SE3.Identity(), carried, None


def _own_frame(model: pin.Model, body: int) -> int | None:
    """The frame that stores a merged link's inertia (the body or its fixed joint), or None
    for the joint's own body."""
    f = model.frames[body]
    if _has_inertia(f.inertia):
        return body
    parent = model.frames[f.parentFrame]
    if parent.type == pin.FrameType.FIXED_JOINT and _has_inertia(parent.inertia):
        return int(f.parentFrame)
    if parent.type == pin.FrameType.FIXED_JOINT:  # a massless merged link
        return body
    return None


def _has_inertia(I: pin.Inertia) -> bool:
    return bool(I.mass != 0.0 or np.any(I.inertia != 0.0))
