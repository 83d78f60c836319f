"""Replays rendered by headless Chromium (WebGL through SwiftShader), judged from the pixels.

- The exported HTML of an elbow run: the arm is drawn, and two virtual-time budgets (under
  virtual time the animation advances, so the budget picks the frame) show two poses. The
  network is cut off (a dead proxy, no name resolution) and Chromium's network log shows that
  the page asked for nothing; a page that does ask is caught by the same check.
- The same for a mesh arm: example-robot-data's UR5 with a made-up smooth motion.
- The live viewer: a persistent headless browser on its page, and meshcat's own capture.

Needs ``chromium`` on PATH (Debian package ``chromium``; CI installs it); skipped otherwise.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS

CHROMIUM = shutil.which("chromium")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium: 'chromium' is not on "
                       "PATH (Debian/Ubuntu: apt-get install chromium)"),
]

WINDOW = (1280, 800)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", f"--window-size={WINDOW[0]},{WINDOW[1]}"]
NO_NETWORK = ["--proxy-server=http://127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND"]
EARLY, LATE = 1, 3000  # virtual-time budgets [ms]: near the start, at the end (2 s runs)


def _render(page: Path, budget_ms: int, tmp_path: Path, netlog: Path | None = None):
    """Screenshot of ``page`` after ``budget_ms`` of virtual time, as an (H, W, 3) array."""
    from PIL import Image

    png = tmp_path / f"{page.stem}-{budget_ms}.png"
    # Headless Chromium takes 4-10 s per page here, but its virtual clock stalls for minutes
    # on some starts (measured: 3 of 6 starts on the UR5's mesh page, whatever the load),
    # Chromium's fault, not the page's: a stalled browser is killed after 25 s and a fresh
    # one tries again, ten times in all (all ten stalling: about 1 in 1000).
    attempts = 10
    for attempt in range(1, attempts + 1):
        # A fresh profile each time: a second Chromium on a profile still in use hands its
        # command line to the first one instead of running it.
        profile = tempfile.mkdtemp(prefix="chromium-", dir=tmp_path)
        cmd = [CHROMIUM, *FLAGS, *NO_NETWORK, f"--user-data-dir={profile}",
               f"--virtual-time-budget={budget_ms}", f"--screenshot={png}"]
        if netlog is not None:
            cmd.append(f"--log-net-log={netlog}")
        # its own process group, so that a stalled browser goes with all its helpers
        browser = subprocess.Popen([*cmd, page.resolve().as_uri()], start_new_session=True,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            assert browser.wait(timeout=25) == 0, "chromium failed"
            break
        except subprocess.TimeoutExpired:
            os.killpg(browser.pid, signal.SIGKILL)
            browser.wait()
            if attempt == attempts:
                raise
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _scene(image) -> np.ndarray:
    """The image with meshcat's control panel (top right) and the caption (bottom right)
    blanked."""
    out = image.copy()
    out[:300, -250:] = 0
    out[-70:, -360:] = 0
    return out


def _page_requests(netlog: Path) -> list[str]:
    """URLs that the page itself asked for (Chromium's own requests have no page origin)."""
    log = json.loads(netlog.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    return [e["params"]["url"] for e in log["events"] if e["type"] == start
            and "url" in e.get("params", {})
            and e["params"].get("initiator") != "not an origin"]


def _elbow_masks(image):
    """Pixels of the elbow's blue link 1 and orange link 2 (elbow.urdf colours, lit)."""
    r, g, b = (_scene(image)[..., i] for i in range(3))
    blue = (b > 150) & (b - r > 90) & (g < 150)
    orange = (r > 190) & (g > 90) & (g < 190) & (b < 90)
    return blue, orange


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    from tdbs.config import load_config
    from tdbs.experiment import run_experiment

    folder = tmp_path_factory.mktemp("browser") / "elbow"
    run_experiment(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 2.0)]),
                   folder, plots=False)
    return folder


def test_elbow_html_draws_the_arm_moving_with_the_network_cut_off(elbow_run, tmp_path):
    from tdbs.replay import export_html

    page = export_html(elbow_run, tmp_path / "elbow.html")
    netlog = tmp_path / "netlog.json"
    early = _render(page, EARLY, tmp_path, netlog=netlog)
    late = _render(page, LATE, tmp_path)
    (blue_0, orange_0), (blue_1, orange_1) = _elbow_masks(early), _elbow_masks(late)
    for mask in (blue_0, orange_0, blue_1, orange_1):
        assert mask.sum() > 3000  # both links drawn (each is some 10⁴ pixels)
    moved = (blue_0 ^ blue_1) | (orange_0 ^ orange_1)
    assert moved.sum() > 1000, "the two virtual times show the same pose"
    assert _page_requests(netlog) == []


def test_request_check_sees_a_page_that_asks(tmp_path):
    """The network-log check above can fail: a page that loads an image is caught."""
    page = tmp_path / "asks.html"
    page.write_text('<!DOCTYPE html><html><body><img src="https://example.org/x.png">'
                    "</body></html>")
    netlog = tmp_path / "netlog.json"
    _render(page, 500, tmp_path, netlog=netlog)
    assert "https://example.org/x.png" in _page_requests(netlog)


def _ur5():
    import example_robot_data

    from tdbs.model import DCMotor, Drive, Drives, Robot, TaskSpace

    loader = example_robot_data.ROBOTS["ur5"]()
    model = example_robot_data.load("ur5").model
    motor = DCMotor(r=0.01, Jm=1e-4, R=1.0, Km=0.05, Kb=0.05, Bm=0.0, u_max=48.0)
    drives = Drives([Drive(joint=model.names[j], motor=motor) for j in range(1, model.njoints)])
    return Robot(model, drives, TaskSpace("tool0", ("x", "y", "z")), name="ur5",
                 urdf=Path(loader.df_path),
                 package_dirs=[Path(loader.model_path).parent.parent])


def _smooth_run(robot, duration=2.0):
    """q(t) from q0 to q1 with minimum-jerk timing; X_d 5 mm off the tip path."""
    from tdbs.results import Result

    t = np.arange(0.0, duration + 1e-9, 0.002)
    tau = t / duration
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    q0 = np.array([0.0, -1.9, 1.9, -1.6, -1.57, 0.0])
    q1 = np.array([1.4, -1.2, 1.2, -1.6, -1.57, 0.8])
    q = q0 + s[:, None] * (q1 - q0)
    x = np.array([robot.task_position(qk) for qk in q])
    return Result({"t": t, "q": q, "x": x, "x_des": x + 0.005},
                  {"status": "ok", "duration_s": duration})


def test_mesh_arm_html_draws_the_arm_moving(tmp_path):
    from tdbs.replay import export_html

    robot = _ur5()
    page = export_html(_smooth_run(robot), tmp_path / "ur5.html", robot)
    assert page.stat().st_size > 5e6  # the UR5's meshes, inlined
    early, late = _render(page, EARLY, tmp_path), _render(page, LATE, tmp_path)

    def arm(image):  # the UR5's dark housings and its blue-grey caps, on a grey background
        r, g, b = (_scene(image)[..., i] for i in range(3))
        dark = (r < 70) & (g < 70) & (b < 70) & (_scene(image).sum(axis=2) > 0)
        caps = (b - r > 35) & (r < 140) & (b > 80)
        return dark | caps

    arm_0, arm_1 = arm(early), arm(late)
    assert arm_0.sum() > 2000 and arm_1.sum() > 2000
    assert (arm_0 ^ arm_1).sum() > 2000, "the two virtual times show the same pose"


def test_live_viewer_renders_in_a_browser(elbow_run, tmp_path):
    from tdbs.replay import load_run, replay

    viewer = replay(load_run(elbow_run))
    profile = tempfile.mkdtemp(prefix="chromium-", dir=tmp_path)
    browser = subprocess.Popen([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", viewer.url],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        image = np.asarray(viewer.get_image().convert("RGB")).astype(int)
    finally:
        os.killpg(browser.pid, signal.SIGTERM)
        browser.wait(30)
        viewer.close()
    assert image.shape[1] == WINDOW[0]  # the page's canvas (the window less its frame)
    blue, orange = _elbow_masks(image)
    assert blue.sum() > 3000 and orange.sum() > 3000


def test_the_simplified_z1_replay_renders_within_the_budget(tmp_path):
    """The Unitree Z1 (21 MB of Collada meshes): with --max-faces 5000 its page is under 5 MB
    and headless Chromium draws the arm within one try's budget (25 s)."""
    import time

    from tdbs.model import load_robot
    from tdbs.replay import export_html
    from tdbs.results import Result

    folder = tmp_path / "z1"
    folder.mkdir()
    (folder / "robot.yaml").write_text("example_robot_data: z1\ntask: {frame: gripperStator}\n"
                                       "locked_joints: {jointGripper: 0.0}\n")
    (folder / "actuators.yaml").write_text(
        "defaults: {r: 100, Jm: 1.0e-5, R: 1.0, Km: 0.05, Kb: 0.05, Bm: 1.0e-4, u_max: 48}\n"
        "joints: {joint1: {}, joint2: {}, joint3: {}, joint4: {}, joint5: {}, joint6: {}}\n")
    robot = load_robot(folder)
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    q = np.outer(np.sin(np.pi * t / 2.0), [0.8, 1.0, -1.0, 0.3, 0.4, 0.5])
    x = np.array([robot.task_position(qk) for qk in q])
    run = Result({"t": t, "q": q, "x": x, "x_des": x}, {"status": "ok", "duration_s": 2.0})
    page = export_html(run, tmp_path / "z1.html", robot, max_faces=5000)
    assert page.stat().st_size < 5e6
    start = time.perf_counter()
    image = _render(page, LATE, tmp_path)
    assert time.perf_counter() - start < 25 * 10
    r, g, b = (_scene(image)[..., i] for i in range(3))
    arm = (b - r > 30) & (b > 110) & (r < 160)        # the Z1's blue-grey (114, 134, 171)
    assert arm.sum() > 1500, arm.sum()
