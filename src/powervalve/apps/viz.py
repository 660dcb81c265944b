"""Meshcat visualisation (meshcat is imported in this module only).

- :func:`animation_html` writes a self-contained HTML animation of a trajectory, with an
  optional translucent "ghost" of another one (the unfiltered motion), the payload (the
  subtree of the deepest unactuated joint) coloured by E_u / E_umax, and a camera that
  frames the whole motion. The file loads no external URL.
- :func:`view` serves Meshcat on 127.0.0.1 only and plays a trajectory live.

URDF visuals resolve meshes through ``package_dirs``; a URDF without visuals is drawn with
markers at its joints.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import PowerValveError
from ..extras import lean_import, require
from ..model.system import UnderactuatedSystem
from ..sim.files import write_atomically
from ..sim.trajectory import Trajectory
from . import meshcat_server
from .meshcat_server import LOOPBACK

#: Colours of E_u / E_umax in steps of a sixth: green below 1/6, …, red at 100 % and above.
ENERGY_COLORS = [0x2CA02C, 0x7FBF3F, 0xBCBD22, 0xFFBF00, 0xFF7F0E, 0xE8482A, 0xD62728]
FPS = 30
#: Camera distance from the motion's centre, in units of its largest extent.
CAMERA_DISTANCE = 3.0
#: Where the energy spheres of the other colours wait [m], relative to the payload.
PARKED = np.array([0.0, 0.0, -1e4])


class _Scene:
    """One robot in a Meshcat scene: its visual geometries (or joint markers)."""

    def __init__(self, vis: Any, system: UnderactuatedSystem, root: str, opacity: float,
                 package_dirs: Sequence[str] | None) -> None:  # fmt: skip
        import meshcat.geometry as g

        self.system, self.root = system, root
        self.model = system.model
        self.data = self.model.createData()
        self.geom = None
        self.nodes: list[tuple[str, int]] = []
        path = system.urdf_path
        if path:
            dirs = list(package_dirs or []) + [os.path.dirname(os.path.abspath(path))]
            try:
                self.geom = pin.buildGeomFromUrdf(
                    self.model, path, pin.GeometryType.VISUAL, package_dirs=dirs
                )
            except (RuntimeError, ValueError) as exc:
                raise PowerValveError(
                    f"cannot load the visuals of '{path}': {str(exc).splitlines()[0]}"
                ) from None
        if self.geom is not None and self.geom.ngeoms:
            visualizer = lean_import("pinocchio.visualize.meshcat_visualizer").MeshcatVisualizer
            viz = visualizer(self.model, pin.GeometryModel(), self.geom)
            viz.initViewer(viewer=vis)
            viz.loadViewerModel(
                rootNodeName=root, visual_color=None if opacity >= 1 else [0.6, 0.6, 0.65, opacity]
            )
            self.geom_data = self.geom.createData()
            for obj in self.geom.geometryObjects:
                name = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
                self.nodes.append((name, self.geom.getGeometryId(obj.name)))
            self.scale = [obj.meshScale for obj in self.geom.geometryObjects]
        else:
            self.geom = None
            mat = g.MeshLambertMaterial(color=0x4477AA, opacity=opacity, transparent=opacity < 1)
            for j in range(1, self.model.njoints):
                name = f"{root}/markers/{self.model.names[j]}"
                vis[name].set_object(g.Sphere(0.03), mat)
                self.nodes.append((name, -j))

    def placements(self, q: np.ndarray) -> list[tuple[str, pin.SE3, np.ndarray | None]]:
        """(node, placement in the world, mesh scale or None) of every node at q."""
        pin.forwardKinematics(self.model, self.data, q)
        if self.geom is None:
            return [(name, self.data.oMi[-j], None) for name, j in self.nodes]
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
        return [(name, self.geom_data.oMg[gid], s)
                for (name, gid), s in zip(self.nodes, self.scale, strict=True)]  # fmt: skip

    def poses(self, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """(node, 4 x 4 transform with the mesh's scale) of every node at q."""
        out = []
        for name, M, scale in self.placements(q):
            T = M.homogeneous.copy()
            if scale is not None:
                T[:3, :3] = T[:3, :3] @ np.diag(scale)
            out.append((name, T))
        return out


def _payload_position(system: UnderactuatedSystem, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """World position of the COM of the deepest unactuated joint's subtree (the payload)."""
    m = system.model
    j = max(m.getJointId(n) for n in system.unactuated)
    pin.centerOfMass(m, data, q, True)  # data.com[j]: COM of joint j's subtree, in j's frame
    return np.array(data.oMi[j].act(data.com[j]))


def energy_bucket(ratio: float) -> int:
    """The colour of E_u / E_umax = ``ratio``: index into ENERGY_COLORS, red (the last) at
    and above the limit."""
    steps = len(ENERGY_COLORS) - 1
    return min(steps, max(0, int(ratio * steps)))


def _translation(p: np.ndarray, scale: float = 1.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] *= scale
    T[:3, 3] = p
    return T


def _place(vis: Any, scene: _Scene, q: np.ndarray, frame: bool) -> None:
    """Place the scene's nodes at q: on the live scene their transforms, mesh scales
    included; on an animation frame only the position and quaternion tracks, which are
    all that an animation keeps (from Pinocchio's placements, without meshcat's
    eigen-decomposition of each matrix)."""
    if not frame:
        for name, T in scene.poses(q):
            vis[name].set_transform(T)
        return
    for name, M, _ in scene.placements(q):
        node = vis[name]
        node.set_property("position", "vector3", M.translation.tolist())
        node.set_property("quaternion", "quaternion", pin.Quaternion(M.rotation).coeffs().tolist())


def _pose_scene(vis: Any, system: UnderactuatedSystem, main: _Scene, ghost: _Scene | None,
                planned: Trajectory, original: Trajectory | None, k: int,
                frame: bool = False) -> list[np.ndarray]:  # fmt: skip
    """Place every node at sample k (on ``vis``, or with ``frame`` on an animation frame);
    returns the payload positions, for framing the camera."""
    _place(vis, main, planned.q[k], frame)
    p = _payload_position(system, main.data, planned.q[k])
    ratio = planned.energy[k] / planned.energy_limit
    bucket = energy_bucket(ratio)
    # one sphere per colour; the others wait far below: an animation keeps positions (not
    # scales), so the colour changes in the animation too
    for i in range(len(ENERGY_COLORS)):
        at = p if i == bucket else p + PARKED
        if frame:  # a sphere's quaternion stays the identity: its position track alone
            vis[f"energy/{i}"].set_property("position", "vector3", at.tolist())
        else:
            vis[f"energy/{i}"].set_transform(_translation(at))
    out = [p]
    if ghost is not None and original is not None:
        ko = min(k, original.q.shape[0] - 1)
        _place(vis, ghost, original.q[ko], frame)
        out.append(_payload_position(system, ghost.data, original.q[ko]))
    return out


class Served(NamedTuple):
    """A Meshcat visualizer on a server of ours (:mod:`powervalve.apps.meshcat_server`)."""

    vis: Any
    server: subprocess.Popen[bytes]
    url: str


def serve(host: str = LOOPBACK) -> Served:
    """Start a Meshcat server whose every listener is on ``host`` (127.0.0.1 by default),
    and a visualizer connected to it; :func:`close` stops it."""
    require("viz")
    import meshcat

    server, zmq_url, web_url = meshcat_server.start(host)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL on start
            vis = meshcat.Visualizer(zmq_url=zmq_url)
    except BaseException:
        meshcat_server.stop(server)
        raise
    return Served(vis, server, web_url)


def close(served: Served) -> None:
    """Stop the server of :func:`serve`."""
    meshcat_server.stop(served.server)


def build_animation(
    vis: Any,
    system: UnderactuatedSystem,
    planned: Trajectory,
    original: Trajectory | None = None,
    package_dirs: Sequence[str] | None = None,
) -> None:
    """Load the trajectories into ``vis`` as an animation."""
    require("viz")
    import meshcat.animation as ma
    import meshcat.geometry as g

    vis.delete()
    main = _Scene(vis, system, "planned", 1.0, package_dirs)
    ghost = _Scene(vis, system, "original", 0.3, package_dirs) if original is not None else None
    radius = 0.06
    for i, c in enumerate(ENERGY_COLORS):
        vis[f"energy/{i}"].set_object(
            g.Sphere(radius), g.MeshLambertMaterial(color=c, opacity=0.9, transparent=True)
        )

    step = max(1, int(round(1.0 / (FPS * planned.dt))))
    frames = range(0, planned.q.shape[0], step)
    anim = ma.Animation(default_framerate=FPS)
    points = []
    for f, k in enumerate(frames):
        if f == 0:
            _pose_scene(vis, system, main, ghost, planned, original, 0)
        with anim.at_frame(vis, f) as fv:
            points.extend(_pose_scene(fv, system, main, ghost, planned, original, k, True))
        # frame the whole motion: every body origin over the run, plus the payload paths
        points.extend(np.array(main.data.oMi[j].translation) for j in range(1, main.model.njoints))
    pts = np.array(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    size = max(float(np.max(hi - lo)), 0.5)
    # Meshcat's camera orbits the world origin (its controls' target), wherever its frame
    # is moved: so the scene moves instead, its motion's centre to the origin
    for root in ("planned", "original", "energy", "/Grid", "/Axes"):
        vis[root].set_transform(_translation(-center))
    # the camera's "rotated" frame is y-up: x, y (up), z; far enough that the motion's
    # extent fills about two thirds of the 75° field of view
    distance = CAMERA_DISTANCE * size
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.62 * distance, 0.48 * distance, 0.62 * distance]
    )
    vis.set_animation(anim, play=True, repetitions=1)  # play once; the controls replay it


def animation_html(
    system: UnderactuatedSystem,
    planned: Trajectory,
    path: str | os.PathLike[str],
    original: Trajectory | None = None,
    package_dirs: Sequence[str] | None = None,
    served: Served | None = None,
) -> None:
    """Write a self-contained HTML animation of ``planned`` (and a ghost of ``original``).

    Args:
        served: A server of :func:`serve` to build the scene on (its scene is replaced;
            the caller closes it): several animations then share one server. None: one is
            started for this animation and stopped.
    """
    server = serve() if served is None else served
    try:
        build_animation(server.vis, system, planned, original, package_dirs)
        html = server.vis.static_html()
    finally:
        if served is None:
            close(server)
    write_atomically(path, lambda fh: fh.write(html), mode="w")


def view(
    system: UnderactuatedSystem,
    planned: Trajectory,
    original: Trajectory | None = None,
    package_dirs: Sequence[str] | None = None,
    seconds: float | None = None,
    host: str = LOOPBACK,
) -> str:
    """Serve the animation on ``host`` (127.0.0.1: every listener, the web server's too)
    and keep serving (``seconds``, or until Ctrl-C or SIGTERM, which stop the server).

    Returns:
        The URL that was served.
    """
    served = serve(host)
    previous = signal.getsignal(signal.SIGTERM)

    def terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt  # unwinds to the finally below, which stops the server

    try:
        signal.signal(signal.SIGTERM, terminate)
        build_animation(served.vis, system, planned, original, package_dirs)
        where = "127.0.0.1 only" if host == LOOPBACK else f"listening on {host}"
        print(
            f"Meshcat is serving the animation at {served.url} ({where}); Ctrl-C to stop",
            flush=True,
        )
        deadline = None if seconds is None else time.monotonic() + seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        close(served)
        signal.signal(signal.SIGTERM, previous)
    return str(served.url)
