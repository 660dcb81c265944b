"""``powervalve inspect URDF``: what a URDF holds, and which joints look unactuated.

yourdfpy reads the joints and links; Pinocchio validates the model (yourdfpy's own
``validate()`` accepts, for instance, a joint whose child link is missing).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from typing import Any

from ..exceptions import PowerValveError, URDFError
from ..model.urdf import build_model, read_urdf, suggest_unactuated


@dataclass(frozen=True)
class JointInfo:
    name: str
    type: str
    axis: tuple[float, float, float] | None
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None
    mimic: str | None


@dataclass(frozen=True)
class URDFReport:
    path: str
    robot: str
    joints: list[JointInfo]
    links: list[tuple[str, float]]
    """(link, mass [kg])."""
    suggested_unactuated: list[str]
    suggestion_error: str
    nq: int
    nv: int

    def text(self) -> str:
        out = io.StringIO()
        w = out.write
        w(
            f"{self.path}: robot '{self.robot}', Pinocchio model nq = {self.nq}, nv = {self.nv} (valid)\n\n"
        )
        width = (
            max([len("joint")] + [len(j.name) for j in self.joints]) + 2
        )  # long names do not run on
        w(
            f"{'joint':<{width}}{'type':<12}{'axis':<18}{'lower':>11}{'upper':>11}{'effort':>9}{'velocity':>10}  mimic\n"
        )
        for j in self.joints:
            axis = "" if j.axis is None else " ".join(f"{a:g}" for a in j.axis)
            f = lambda x: "" if x is None else f"{x:g}"  # noqa: E731
            w(
                f"{j.name:<{width}}{j.type:<12}{axis:<18}{f(j.lower):>11}{f(j.upper):>11}{f(j.effort):>9}{f(j.velocity):>10}  {j.mimic or ''}\n"
            )
        lw = max([len("total")] + [len(name) for name, _ in self.links]) + 2
        w(f"\n{'link':<{lw}}{'mass [kg]':>10}\n")
        for name, mass in self.links:
            w(f"{name:<{lw}}{mass:>10.6g}\n")
        total = sum(m for _, m in self.links)
        w(f"{'total':<{lw}}{total:>10.6g}\n\n")
        if self.suggested_unactuated:
            w("suggested unactuated joints: " + ", ".join(self.suggested_unactuated) + "\n")
        else:
            w(f"no unactuated joints suggested: {self.suggestion_error}\n")
        return out.getvalue()


def inspect_urdf(path: str | os.PathLike[str]) -> URDFReport:
    """Read a URDF with yourdfpy, validate it with Pinocchio, and suggest unactuated joints.

    Raises:
        URDFError: Missing, malformed, or rejected by Pinocchio.
    """
    import yourdfpy

    p = os.fspath(path)
    text = read_urdf(p, mimic="independent")
    model = build_model(text, p, mimic="independent")  # Pinocchio is the validator
    try:
        robot = yourdfpy.URDF.load(
            p, build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False
        )
    except Exception as exc:  # yourdfpy raises many kinds; wrap them all
        raise URDFError(f"yourdfpy cannot read '{p}': {exc}", p) from None
    joints = []
    for j in robot.robot.joints:
        lim = j.limit
        joints.append(JointInfo(
            name=j.name, type=j.type,
            axis=None if j.type == "fixed" or j.axis is None else _axis(j.axis),
            lower=None if lim is None or lim.lower is None else float(lim.lower),
            upper=None if lim is None or lim.upper is None else float(lim.upper),
            effort=None if lim is None or lim.effort is None else float(lim.effort),
            velocity=None if lim is None or lim.velocity is None else float(lim.velocity),
            mimic=None if j.mimic is None else f"{j.mimic.joint} x{j.mimic.multiplier or 1:g} + {j.mimic.offset or 0:g}",
        ))  # fmt: skip
    links = [(lk.name, float(lk.inertial.mass) if lk.inertial is not None and lk.inertial.mass is not None else 0.0)
             for lk in robot.robot.links]  # fmt: skip
    try:
        suggested, err = suggest_unactuated(text, p), ""
    except PowerValveError as exc:
        suggested, err = [], str(exc)
    return URDFReport(
        p, robot.robot.name, joints, links, suggested, err, int(model.nq), int(model.nv)
    )


def _axis(axis: Any) -> tuple[float, float, float]:
    x, y, z = (float(a) for a in axis)
    return (x, y, z)
