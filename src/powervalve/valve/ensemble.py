"""The valve's kernel over an uncertainty box (docs/design.md §8): the nominal model gives the
directions (the reference, isolating and extracting accelerations), and every vertex model
judges them. E_u is the largest vertex energy (an exact bound over the box, see
:mod:`powervalve.uncertainty`); a prediction is the largest of the vertex models' own
predictions, each from its own dynamics and its own P_u."""

from __future__ import annotations

import numpy as np

from ..system import UnderactuatedSystem
from .prediction import Evaluator, Prediction


class RobustEvaluator(Evaluator):
    """An :class:`Evaluator` of the nominal system whose energy and predictions are the worst
    case over ``members``, the systems at the box's vertices.

    Cost: each evaluated state costs one nominal evaluation plus one per member, and each
    prediction one per member; so about (1 + members) times the nominal valve's step.
    """

    def __init__(self, system: UnderactuatedSystem, members: list[UnderactuatedSystem]) -> None:
        super().__init__(system)
        self.systems = members
        self.members = [Evaluator(m) for m in members]
        # E_u is bounded by the vertices; the nominal U separates only if every vertex's does
        self.gravity_separates = self.gravity_separates and all(
            m.gravity_separates for m in self.members
        )
        for m in self.members:
            m.gravity_separates = self.gravity_separates

    def evaluate(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray | None = None) -> None:
        super().evaluate(q, v, a_ref)
        for m in self.members:
            m.evaluate(q, v, a_ref)
        self.E = max(m.E for m in self.members)

    def prepare_prediction(self) -> None:
        super().prepare_prediction()
        for m in self.members:
            m.prepare_prediction()

    def far_bound(
        self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray, brake: float = 0.0
    ) -> tuple[float, float]:
        bound = flow = -np.inf
        for m in self.members:
            b, f = m.far_bound(a_a, _power(m, a_a), dt, m.unactuated(a_a), brake)
            bound, flow = max(bound, b), max(flow, f)
        return bound, flow

    def predict(self, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray | None = None,
                heun: bool = False, brake: float = 0.0) -> Prediction:  # fmt: skip
        """The largest of the members' predictions (``P0`` and ``a_u``, the nominal model's,
        are recomputed for each member)."""
        f = peak = flow = -np.inf
        for m in self.members:
            p = m.predict(a_a, _power(m, a_a), dt, None if m.K is not None else m.unactuated(a_a),
                          heun, brake)  # fmt: skip
            f, peak, flow = max(f, p.f), max(peak, p.peak), max(flow, p.flow)
        return Prediction(f, peak, flow)


def _power(m: Evaluator, a_a: np.ndarray) -> float:
    """P_u(a_a) = wᵀ a_a + b of an evaluated member."""
    return float(m.w @ a_a) + m.b
