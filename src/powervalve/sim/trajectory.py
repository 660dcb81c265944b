"""The result of a simulation, and its .npz / CSV files (the README's "Result file")."""

from __future__ import annotations

import csv
import os
import zipfile
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import OutputError
from ..model.integrate import fine_grid_peak
from .files import write_atomically

#: :meth:`Trajectory.held_back`: E_u "sits at the limit" within this fraction of E_umax.
HELD_AT_LIMIT = 0.05


@dataclass(frozen=True, repr=False)
class Trajectory:
    """A simulated trajectory. N samples, N + 1 states.

    Attributes:
        t: Sample times t_k = k dt [s], (N+1,).
        q: Configurations at the samples, (N+1, nq).
        v: Velocities at the samples, (N+1, nv).
        a: Accelerations applied over [t_k, t_k+1): planned a_a, resulting a_u at t_k, (N, nv).
        a_ref: Reference actuated accelerations before the valve, (N, n_a).
        energy: E_u at the samples [J], (N+1,).
        energy_peak: Largest E_u on the integrator's grid within each sample [J], (N,).
        power: P_u after the valve [W], (N,).
        power_limit: P_umax [W], (N,).
        beta: The valve's β, (N,).
        active: The valve changed the reference, (N,) bool.
        status: :class:`powervalve.ValveStatus` codes, (N,) int8.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    a_ref: np.ndarray
    energy: np.ndarray
    energy_peak: np.ndarray
    power: np.ndarray
    power_limit: np.ndarray
    beta: np.ndarray
    active: np.ndarray
    status: np.ndarray
    q_names: list[str]
    v_names: list[str]
    actuated: list[str]
    unactuated: list[str]
    energy_limit: float
    dt: float
    gravity: np.ndarray
    mode: str
    substeps: int
    prismatic: list[str] = field(default_factory=list)
    """Joints whose coordinate is a length [m] (the others are angles [rad])."""
    urdf: str = ""
    """The URDF the system came from, if any (for ``powervalve view``)."""
    plan_time: float = float("nan")
    """Planned runs: the total planning wall time [s]."""
    plan_iterations: int = 0
    """Planned runs: the planner's SQP iterations, over every move."""
    plan_status: list[str] = field(default_factory=list)
    """Planned runs: each move's :class:`powervalve.PlanStatus` value (empty otherwise)."""
    torque: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """The actuated torques of the filtered motion at each sample's start, (N, n_a) [N m or
    N]: inverse dynamics of the model with a_u from eq. (7), in ``actuated`` order."""
    energy_reference: str = ""
    """Where E_u's potential is measured from: "rest" or "equilibrium"."""

    def __repr__(self) -> str:
        N = self.a.shape[0]
        planned = f", {len(self.plan_status)} moves planned" if self.planned else ""
        return (
            f"Trajectory({N} samples of {self.dt:g} s = {N * self.dt:g} s, nq = {self.q.shape[1]}, "
            f"nv = {self.v.shape[1]}, mode {self.mode!r}, peak E_u {self.peak_energy:.4g} J = "
            f"{self.peak_ratio:.4f} x E_umax, not held on {self.cannot_hold_steps} samples{planned})"
        )

    @property
    def peak_energy(self) -> float:
        """The largest E_u on the fine grid over the whole run [J]."""
        return fine_grid_peak(self.energy, self.energy_peak)

    @property
    def peak_ratio(self) -> float:
        """peak_energy / energy_limit."""
        return self.peak_energy / self.energy_limit

    @property
    def active_time(self) -> float:
        """Time during which the valve changed the reference [s]."""
        return float(self.active.sum() * self.dt)

    def held_back(self, within: float = HELD_AT_LIMIT) -> np.ndarray:
        """The samples, (N,) bool, at which the valve changed the reference while E_u sat at
        the limit (within ``within`` of E_umax at the sample's start): there it holds the
        reference back to keep the bound, and the motion falls behind the reference's."""
        return self.active & (self.energy[:-1] >= (1.0 - within) * self.energy_limit)

    @property
    def held_back_time(self) -> float:
        """The time the valve held the reference back at the limit [s] (:meth:`held_back`)."""
        return float(np.count_nonzero(self.held_back()) * self.dt)

    @property
    def cannot_hold_steps(self) -> int:
        """Samples where the valve reported that the bound may not hold (CANNOT_HOLD or
        UNRESOLVED)."""
        from ..valve import ValveStatus

        return int(
            np.count_nonzero(
                (self.status == ValveStatus.CANNOT_HOLD) | (self.status == ValveStatus.UNRESOLVED)
            )
        )

    def coordinate(self, name: str) -> np.ndarray:
        """The time series of one q coordinate, by name."""
        if name not in self.q_names:
            from ..exceptions import UnknownJointError

            raise UnknownJointError(name, self.q_names, "coordinates")
        return self.q[:, self.q_names.index(name)]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the .npz contract, plus ``status``, ``actuated``, ``mode``,
        ``torque`` and ``energy_reference``."""
        return {
            "t": self.t,
            "q": self.q,
            "v": self.v,
            "a": self.a,
            "a_ref": self.a_ref,
            "energy": self.energy,
            "energy_peak": self.energy_peak,
            "power": self.power,
            "power_limit": self.power_limit,
            "beta": self.beta,
            "active": self.active.astype(bool),
            "status": self.status,
            "q_names": np.array(self.q_names, dtype=str),
            "v_names": np.array(self.v_names, dtype=str),
            "unactuated": np.array(self.unactuated, dtype=str),
            "actuated": np.array(self.actuated, dtype=str),
            "energy_limit": np.array(float(self.energy_limit)),
            "dt": np.array(float(self.dt)),
            "gravity": np.asarray(self.gravity, dtype=float),
            "mode": np.array(self.mode),
            "substeps": np.array(int(self.substeps)),
            "prismatic": np.array(self.prismatic, dtype=str),
            "urdf": np.array(self.urdf),
            "torque": self.torque,
            "energy_reference": np.array(self.energy_reference),
            **self._plan_arrays(),
        }

    @property
    def planned(self) -> bool:
        """The reference was planned (:class:`powervalve.PlannedReference`)."""
        return bool(self.plan_status)

    def _plan_arrays(self) -> dict[str, np.ndarray]:
        if not self.planned:
            return {}
        return {
            "plan_time": np.array(float(self.plan_time)),
            "plan_iterations": np.array(int(self.plan_iterations)),
            "plan_status": np.array(self.plan_status, dtype=str),
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the .npz result file atomically (loadable with ``allow_pickle=False``).

        The file is deterministic: the same trajectory gives the same bytes (the zip
        entries carry a fixed timestamp).
        """
        arrays = self.arrays()
        write_atomically(path, lambda fh: _write_npz(fh, arrays))

    def save_csv(self, path: str | os.PathLike[str]) -> None:
        """Write one row per sample k < N: t, q, v, a, a_ref, E_u, peak, P_u, P_umax, β, active."""
        header = (
            ["t"]
            + [f"q[{n}]" for n in self.q_names]
            + [f"v[{n}]" for n in self.v_names]
            + [f"a[{n}]" for n in self.v_names]
            + [f"a_ref[{n}]" for n in _actuated_v_names(self)]
            + ["energy", "energy_peak", "power", "power_limit", "beta", "active", "status"]
        )
        N = self.a.shape[0]

        def writer(fh: Any) -> None:
            w = csv.writer(fh)
            w.writerow(header)
            for k in range(N):
                w.writerow(
                    [repr(float(self.t[k]))]
                    + [repr(float(x)) for x in self.q[k]]
                    + [repr(float(x)) for x in self.v[k]]
                    + [repr(float(x)) for x in self.a[k]]
                    + [repr(float(x)) for x in self.a_ref[k]]
                    + [
                        repr(float(x))
                        for x in (
                            self.energy[k],
                            self.energy_peak[k],
                            self.power[k],
                            self.power_limit[k],
                            self.beta[k],
                        )
                    ]
                    + [int(bool(self.active[k])), int(self.status[k])]
                )

        write_atomically(path, writer, mode="w")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a .npz result file written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as f:
                z = {k: f[k] for k in f.files}
        except FileNotFoundError:
            raise OutputError(str(path), "no such file") from None
        except (OSError, ValueError) as exc:
            from ..exceptions import PowerValveError

            raise PowerValveError(f"'{path}' is not a powervalve result file: {exc}") from None
        return cls(
            t=z["t"], q=z["q"], v=z["v"], a=z["a"], a_ref=z["a_ref"], energy=z["energy"],
            energy_peak=z["energy_peak"], power=z["power"], power_limit=z["power_limit"],
            beta=z["beta"], active=z["active"], status=z.get("status", np.zeros(len(z["beta"]), np.int8)),
            q_names=[str(x) for x in z["q_names"]], v_names=[str(x) for x in z["v_names"]],
            actuated=[str(x) for x in z.get("actuated", [])],
            unactuated=[str(x) for x in z["unactuated"]], energy_limit=float(z["energy_limit"]),
            dt=float(z["dt"]), gravity=z["gravity"], mode=str(z.get("mode", "")),
            substeps=int(z.get("substeps", 0)), prismatic=[str(x) for x in z.get("prismatic", [])],
            urdf=str(z.get("urdf", "")), plan_time=float(z.get("plan_time", np.nan)),
            plan_iterations=int(z.get("plan_iterations", 0)),
            plan_status=[str(x) for x in z.get("plan_status", [])],
            torque=z.get("torque", np.zeros((0, 0))),
            energy_reference=str(z.get("energy_reference", "")),
        )  # fmt: skip


def _write_npz(fh: Any, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed, but with fixed zip timestamps, so output is bit-reproducible."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, value in arrays.items():
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as entry:
                np.lib.format.write_array(entry, np.asanyarray(value), allow_pickle=False)


def _actuated_v_names(tr: Trajectory) -> list[str]:
    un = set(tr.unactuated)
    return [n for n in tr.v_names if n.split(":")[0] not in un]
