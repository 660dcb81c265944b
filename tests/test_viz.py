"""Visualisation: self-contained HTML, drawn in a real headless Chromium; the live viewer
binds to 127.0.0.1; inspect; example-robot-data helpers."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import powervalve as pv
from powervalve.apps import viz
from powervalve.model import robots

from .conftest import CRANE_UNACTUATED, CRANE_URDF, PAPER_TOML, cart_pendulum_urdf, write
from .test_cli import cli

#: The module's fixtures are expensive: its tests share one xdist worker (pyproject's
#: --dist loadgroup), so that they are computed once.
pytestmark = pytest.mark.xdist_group("viz")


@pytest.fixture(scope="module")
def short_runs():
    sc = pv.load_scenario(PAPER_TOML)
    system = sc.system()
    q0 = sc.initial_configuration(system)
    out = {}
    for mode in ("none", None):
        valve = pv.PowerValve(system, 0.025, 0.005, mode=mode)
        out[mode or "valve"] = pv.rollout(valve, sc.reference(system), q0, duration=1.5)
    return system, out


@pytest.fixture(scope="module")
def served():
    """One Meshcat server for the module's scenes (test_html_is_self_contained starts its
    own, as animation_html does when given none)."""
    server = viz.serve()
    yield server
    viz.close(server)


def test_html_is_self_contained(tmp_path, short_runs):
    system, runs = short_runs
    path = tmp_path / "a.html"
    viz.animation_html(system, runs["valve"], path, original=runs["none"])
    html = path.read_text()
    assert "<html" in html.lower() and len(html) > 100_000
    urls = set(re.findall(r"""(?:src|href)\s*=\s*["'](https?:)?//""", html))
    assert not urls, urls
    assert not re.search(
        r"""https?://(?!www\\.w3\\.org)[a-z0-9.-]+\\.[a-z]{2,}/[^"' ]*\\.(?:js|css)""", html
    )


def test_urdf_without_visuals_still_animates(tmp_path, served):
    system = pv.UnderactuatedSystem.from_urdf(write(tmp_path, cart_pendulum_urdf()), ["pendulum"])
    valve = pv.PowerValve(system, 0.01, 0.01)
    ref = pv.PDReference(system, [(0.0, {"cart": 0.5})])
    tr = pv.rollout(valve, ref, system.neutral(), duration=0.5)
    viz.animation_html(system, tr, tmp_path / "m.html", served=served)
    assert (tmp_path / "m.html").stat().st_size > 50_000
    scene = viz._Scene(served.vis, system, "r", 1.0, None)
    names = [n for n, _ in scene.nodes]
    assert names == ["r/markers/cart", "r/markers/pendulum"]
    poses = dict(scene.poses(tr.q[-1]))
    assert poses["r/markers/cart"][0, 3] == pytest.approx(tr.q[-1][0])


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


#: The size of each page in the composite screenshot [px].
PAGE_W, PAGE_H = 800, 600


def _launch(chromium: str, html_path, png_path, profile, size: tuple[int, int]):
    """One headless Chromium that screenshots a page, in its own process group. Under
    --virtual-time-budget, Chromium 150 never draws about one WebGL page in three;
    --timeout (a stop after at most 15 s of real time) draws them in about 1 s."""
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run",
           "--disable-default-apps", "--allow-file-access-from-files",
           f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
           "--timeout=15000", f"--screenshot={png_path}", f"file://{html_path}"]  # fmt: skip
    return subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )


def _screenshots(chromium: str, pages: dict[str, Path], tmp: Path) -> dict[str, np.ndarray]:
    """Every page drawn at PAGE_W x PAGE_H, one headless Chromium per page, all at once (each
    mostly waits: about 0.6 s of CPU in 1.2 s). Each attempt is killed whole after 45 s, and
    a page that did not draw is tried again with a fresh profile (three attempts). A grid of
    the pages as iframes in one launch was tried: Chromium 150 never finishes it (five WebGL
    contexts under a virtual time budget)."""
    import os
    import signal

    import matplotlib.image as mpimg

    shots: dict[str, np.ndarray] = {}
    for attempt in range(3):
        todo = [name for name in pages if name not in shots]
        if not todo:
            break
        procs = {
            name: _launch(
                chromium,
                pages[name],
                tmp / f"{name}.png",
                tmp / f"profile-{name}-{attempt}",
                (PAGE_W, PAGE_H),
            )  # fmt: skip
            for name in todo
        }
        for name, proc in procs.items():
            try:
                proc.wait(timeout=45)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                continue
            png = tmp / f"{name}.png"
            if proc.returncode == 0 and png.exists():
                shots[name] = mpimg.imread(str(png))[..., :3]
    missing = [name for name in pages if name not in shots]
    if missing:
        raise AssertionError(f"headless Chromium did not draw {missing} in 3 attempts")
    return shots


@pytest.fixture(scope="module")
def browser_shots(tmp_path_factory, short_runs, served):
    """The pages both browser tests read, drawn in headless Chromium: the crane with its
    unfiltered ghost, an empty Meshcat scene, the crane alone, and the energy indicator at
    rest and at the limit."""
    chromium = _chromium()
    if chromium is None:
        msg = "CHROMIUM IS NOT INSTALLED: the browser tests did not run (apt-get install chromium)"
        warnings.warn(msg, stacklevel=1)
        print(f"\n*** {msg} ***", file=sys.stderr)
        pytest.skip(msg)
    tmp = tmp_path_factory.mktemp("browser")
    system, runs = short_runs
    served.vis.delete()  # the empty scene first: the baseline
    (tmp / "empty.html").write_text(served.vis.static_html())
    viz.animation_html(system, runs["valve"], tmp / "crane.html", runs["none"], served=served)
    viz.animation_html(system, runs["valve"], tmp / "alone.html", served=served)
    tr = runs["valve"]
    k = int(np.argmax(tr.energy))
    # the indicator's pages start on the state they show: the screenshot is taken about
    # when the page has loaded, so the animation's first frame is what it sees
    low = _window(tr, 0, 3)
    high = _window(tr, k, k + 1, energy_limit=0.9 * float(tr.energy[k]))
    viz.animation_html(system, low, tmp / "low.html", served=served)
    viz.animation_html(system, high, tmp / "high.html", served=served)
    names = ("crane", "empty", "alone", "low", "high")
    shots = _screenshots(chromium, {n: tmp / f"{n}.html" for n in names}, tmp)
    return shots, (low, high)


@pytest.mark.browser
def test_crane_is_drawn_in_headless_chromium(browser_shots):
    shots, _ = browser_shots
    crane, blank = shots["crane"], shots["empty"]
    differ = np.abs(crane - blank).sum(axis=2) > 0.1
    assert crane.shape == blank.shape == (PAGE_H, PAGE_W, 3)
    assert differ.mean() > 0.005, (
        f"only {differ.mean():.2%} of the pixels differ from an empty scene"
    )
    # the crane's yellow steel is on screen, framed: large, and inside the picture
    yellow = (crane[..., 0] > 0.6) & (crane[..., 1] > 0.4) & (crane[..., 2] < 0.3)
    assert yellow.mean() > 0.02, yellow.mean()
    rows, cols = np.nonzero(yellow)
    h, w = yellow.shape
    assert rows.min() > 0.05 * h and rows.max() < 0.95 * h, (rows.min(), rows.max())
    assert rows.max() - rows.min() > 0.4 * h  # fills a good part of the height
    # the unfiltered ghost is visible: the same scene without it looks different
    assert (np.abs(crane - shots["alone"]).sum(axis=2) > 0.05).mean() > 0.01


def _tree(pid: int) -> list[int]:
    """pid and its descendants (Linux /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            children = (
                (task / "children").read_text().split() if (task / "children").exists() else []
            )
            todo.extend(int(c) for c in children)
    return out


def _listening(pids: list[int]) -> list[str]:
    """The addresses every process of ``pids`` listens on (TCP, v4 and v6), from /proc."""
    import ipaddress

    inodes = set()
    for p in pids:
        for fd in Path(f"/proc/{p}/fd").glob("*"):
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    out = []
    for table, width in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A" or fields[9] not in inodes:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(fields[1].split(":")[0])
            # /proc prints each 32-bit word of the address in host (little-endian) order
            words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
            out.append(str(ipaddress.ip_address(words if width == 16 else words[:4])))
    return out


def _view_process(tmp_path, short_runs, *extra):
    system, runs = short_runs
    runs["valve"].save(tmp_path / "r.npz")
    proc = subprocess.Popen([sys.executable, "-m", "powervalve.apps.cli", "view", str(tmp_path / "r.npz"), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    line = proc.stdout.readline()
    assert "serving the animation" in line, (
        line,
        proc.stderr.read() if proc.poll() is not None else "",
    )
    return proc, line


def test_live_viewer_listens_on_loopback_only(tmp_path, short_runs):
    """Every listening socket of the viewer and of its children (the Meshcat server: ZeroMQ
    and the web server) is on 127.0.0.1; SIGTERM stops the children too."""
    import signal

    proc, line = _view_process(tmp_path, short_runs, "--seconds", "60")
    try:
        assert "http://127.0.0.1:" in line and "127.0.0.1 only" in line
        pids = _tree(proc.pid)
        assert len(pids) >= 2  # the viewer and its Meshcat server
        addresses = _listening(pids)
        assert len(addresses) >= 2, addresses  # ZeroMQ and the web server
        assert all(a in ("127.0.0.1", "::1") for a in addresses), addresses
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
        time.sleep(0.5)
        alive = [p for p in pids[1:] if Path(f"/proc/{p}").exists() and "zombie" not in _state(p)]
        assert not alive, f"children left running after SIGTERM: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0].lower()
    except (OSError, IndexError):
        return "gone"


def test_live_viewer_returns_its_url(short_runs, capsys):
    system, runs = short_runs
    url = viz.view(system, runs["valve"], seconds=0.2)
    assert url.startswith("http://127.0.0.1:")


def test_inspect_lists_joints_links_and_suggests(tmp_path):
    r = cli("inspect", CRANE_URDF)
    assert r.returncode == 0, r.stderr
    assert "swing_radial" in r.stdout and "revolute" in r.stdout and "0 -1 0" in r.stdout
    assert (
        "payload" in r.stdout
        and "suggested unactuated joints: swing_radial, swing_tangential" in r.stdout
    )
    broken = write(
        tmp_path,
        '<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="nope"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint></robot>',
    )
    r = subprocess.run(
        [sys.executable, "-m", "powervalve.apps.cli", "inspect", str(broken)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1 and "child link [nope]" in r.stderr and r.stderr.count("\n") == 1


def test_auto_unactuated_uses_the_same_inference(caplog):
    with caplog.at_level("INFO", logger="powervalve"):
        system = pv.UnderactuatedSystem.from_urdf(CRANE_URDF, unactuated="auto")
    assert system.unactuated == tuple(CRANE_UNACTUATED)
    assert "picked swing_radial, swing_tangential" in caplog.text


def test_transmissions_decide_when_present(tmp_path):
    urdf = cart_pendulum_urdf().replace(
        "</robot>",
        '<transmission name="t"><type>transmission_interface/SimpleTransmission</type>'
        '<joint name="cart"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
        '<actuator name="m"><mechanicalReduction>1</mechanicalReduction></actuator></transmission></robot>',
    )
    system = pv.UnderactuatedSystem.from_urdf(write(tmp_path, urdf), unactuated="auto")
    assert system.unactuated == ("pendulum",)


def test_example_robot_data_helpers():
    assert robots.urdf_path("ur5").name == "ur5_robot.urdf"
    talos = robots.load("talos", ["root_joint"], free_flyer=True)
    assert talos.n_u == 6 and talos.nv == 38
    with pytest.raises(pv.ModelError, match="did you mean 'ur5'"):
        robots.urdf_path("ur6")


class _Recorder:
    """Stands in for a Meshcat visualizer (or an animation frame): records transforms."""

    def __init__(self):
        self.transforms = {}

    def __getitem__(self, name):
        rec = self

        class Node:
            def set_transform(self, T):
                rec.transforms[name] = np.array(T)

        return Node()


def test_energy_indicator_sits_on_the_payload_and_changes_colour(short_runs, served):
    """The indicator is at the payload's centre of mass in the world (not in the joint's
    frame, which put it at the tower's foot), and its colour follows E_u / E_umax by
    position, which an animation keeps (it drops scales)."""
    system, runs = short_runs
    tr = runs["valve"]
    scene_vis = _Recorder()
    main = viz._Scene(served.vis, system, "planned", 1.0, None)
    import pinocchio as pin

    m, d = system.model, system.model.createData()
    payload = m.getBodyId("payload") if m.existBodyName("payload") else None
    buckets = []
    for k in (0, int(np.argmax(tr.energy))):
        bucket = viz.energy_bucket(tr.energy[k] / tr.energy_limit)
        buckets.append(bucket)
        viz._pose_scene(scene_vis, system, main, None, tr, None, k)
        # the payload's centre of mass, independently: its inertia's lever arm from its frame
        pin.framesForwardKinematics(m, d, tr.q[k])
        inertia = m.inertias[m.frames[payload].parentJoint] if payload is not None else None
        expected = d.oMi[m.frames[payload].parentJoint].act(inertia.lever)
        shown = [i for i in range(len(viz.ENERGY_COLORS))
                 if np.allclose(scene_vis.transforms[f"energy/{i}"][:3, 3], expected, atol=1e-9)]  # fmt: skip
        assert shown == [bucket], (k, shown, bucket)
        assert expected[2] < 1.4  # below the trolley (1.5 m), not at the tower's foot
    assert buckets[0] == 0 and buckets[1] >= 5  # green at rest, red-orange near the limit
    assert (
        viz.energy_bucket(1.0) == len(viz.ENERGY_COLORS) - 1 == viz.energy_bucket(1.7)
    )  # red at the limit


def _window(tr: pv.Trajectory, start: int, stop: int, **changes) -> pv.Trajectory:
    """Samples start..stop of a run (the animation starts on sample start and ends on stop)."""
    from dataclasses import replace

    cut = {name: getattr(tr, name)[start : stop + 1] for name in ("t", "q", "v", "energy")}
    cut |= {
        name: getattr(tr, name)[start:stop]
        for name in (
            "a",
            "a_ref",
            "energy_peak",
            "power",
            "power_limit",
            "beta",
            "active",
            "status",
        )
    }
    return replace(tr, **cut, **changes)


@pytest.mark.browser
def test_energy_indicator_colour_in_headless_chromium(browser_shots):
    """Screenshots of the energy indicator: green at rest, red once E_u reaches E_umax (two
    samples of a run from where E_u is largest, its limit set below that)."""
    shots, (low, high) = browser_shots
    assert viz.energy_bucket(low.energy[-1] / low.energy_limit) == 0
    assert viz.energy_bucket(high.energy[-1] / high.energy_limit) == len(viz.ENERGY_COLORS) - 1

    def shares(img):
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        green = (g > 0.4) & (r < 0.35) & (b < 0.35) & (g > r + 0.15)
        red = (r > 0.55) & (g < 0.3) & (b < 0.3)
        return green.mean(), red.mean()

    green_low, red_low = shares(shots["low"])
    green_high, red_high = shares(shots["high"])
    assert green_low > 3e-4 and red_low < 1e-4, (green_low, red_low)
    assert red_high > 3e-4 and green_high < 1e-4, (green_high, red_high)
