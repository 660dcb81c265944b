"""The valve's kernel over an uncertainty box (docs/design.md §8): the nominal model gives the
directions (the reference, isolating and extracting accelerations), and every vertex model
judges them. E_u is the largest vertex energy (an exact bound over the box, see
:mod:`powervalve.model.uncertainty`); a prediction is the largest of the vertex models' own
predictions, each from its own dynamics and its own P_u."""

from __future__ import annotations

import numpy as np

from ..model.system import UnderactuatedSystem
from .kernel import TAYLOR, Evaluator, Prediction, Response, State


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

    def evaluate(self, q: np.ndarray, v: np.ndarray, a_ref: np.ndarray | None = None) -> State:
        """The nominal state, with E_u the largest vertex energy and the vertices' states."""
        nominal = super().evaluate(q, v, a_ref)
        states = tuple(m.evaluate(q, v, a_ref) for m in self.members)
        return nominal._replace(E=max(st.E for st in states), members=states)

    def response(self, st: State) -> Response:
        nominal = super().response(st)
        return nominal._replace(
            members=tuple(m.response(ms) for m, ms in zip(self.members, st.members, strict=True))
        )

    def far_bound(self, st: State, a_a: np.ndarray, P0: float, dt: float, a_u: np.ndarray,
                  brake: float = 0.0) -> tuple[float, float]:  # fmt: skip
        bound = flow = -np.inf
        for m, ms in zip(self.members, st.members, strict=True):
            b, f = m.far_bound(ms, a_a, _power(ms, a_a), dt, m.unactuated(ms, a_a), brake)
            bound, flow = max(bound, b), max(flow, f)
        return bound, flow

    def predict(self, st: State, a_a: np.ndarray, P0: float, dt: float,
                a_u: np.ndarray | Response, method: str = TAYLOR,
                brake: float = 0.0) -> Prediction:  # fmt: skip
        """The largest of the members' predictions (``P0`` and ``a_u``, the nominal model's,
        are recomputed for each member: from its own :class:`Response` when ``a_u`` is one)."""
        f = peak = flow = -np.inf
        responses = a_u.members if isinstance(a_u, Response) else (None,) * len(self.members)
        for m, ms, mr in zip(self.members, st.members, responses, strict=True):
            p = m.predict(ms, a_a, _power(ms, a_a), dt, m.unactuated(ms, a_a) if mr is None else mr,
                          method, brake)  # fmt: skip
            f, peak, flow = max(f, p.f), max(peak, p.peak), max(flow, p.flow)
        return Prediction(f, peak, flow)


def _power(st: State, a_a: np.ndarray) -> float:
    """P_u(a_a) = wᵀ a_a + b at an evaluated member state."""
    return float(st.w.dot(a_a)) + st.b
