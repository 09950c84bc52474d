"""The meshcat viewer: scene geometry, the animation page, and a headless Chromium render."""

from __future__ import annotations

import base64
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from dualnav.control.builtin import builtin_text
from dualnav.control.robot_run import simulate_robot
from dualnav.control.robot_scenario import load_robot_scenario
from dualnav.errors import DualnavError, InvalidParameter
from dualnav.navigation.sector import ConeSector, Sector
from dualnav.robot_models.description import WorkPlane
from dualnav.viz import meshcat_viewer as mv
from dualnav.viz import scene_geometry as geometry

OBSTACLE = "\n[[obstacles]]\ncenter = [0.0, -0.12]\nradius = 0.03\n"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--window-size=800,600",
    "--virtual-time-budget=4000",
]
# The URDF's arm material "blue" (0.15 0.35 0.75) and "dark_grey" (0.25 0.25 0.28), shaded.
ARM_HUE_DEG = (205.0, 235.0)


@pytest.fixture(scope="module")
def run():
    text = builtin_text("robot", "enclose") + OBSTACLE
    return simulate_robot(load_robot_scenario("enclose-obstacle", text), duration=0.3)


def _commands(html: str) -> list[dict]:
    import umsgpack

    blobs = re.findall(r"base64,([A-Za-z0-9+/=]+)\"", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_importing_viz_loads_neither_meshcat_nor_matplotlib():
    code = (
        "import sys, dualnav.viz; "
        "print(sorted(m for m in ('meshcat', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_lazy_viz_name_resolves():
    import dualnav.viz

    for name in dualnav.viz.__all__:
        assert callable(getattr(dualnav.viz, name))
    assert dualnav.viz.LiveViewer is mv.LiveViewer


def test_sector_mesh_is_the_annular_wedge_in_the_finger_plane():
    sector = Sector.from_degrees(40.0, 15.0, 0.056, 0.076)
    fx, fy = np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
    vertices, faces = geometry.sector_mesh(sector, fx, fy, n_arc=200)
    assert np.allclose(vertices @ np.cross(fx, fy), 0.0)
    rho = np.linalg.norm(vertices, axis=1)
    angle = np.arctan2(vertices @ fy, vertices @ fx)
    assert np.all((rho > sector.d_min - 1e-9) & (rho < sector.d_max + 1e-9))
    assert np.all(np.abs(angle - sector.center) <= sector.half_angle + 1e-9)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    exact = sector.half_angle * (sector.d_max**2 - sector.d_min**2)
    assert area == pytest.approx(exact, rel=1e-3)


def test_cone_mesh_lies_on_the_shell_inside_the_cone():
    cone = ConeSector(np.array([0.2428, 0.2124, 0.9465]), math.radians(25.0), 0.06, 0.115)
    vertices, faces = geometry.cone_mesh(cone)
    rho = np.linalg.norm(vertices, axis=1)
    assert np.all(np.isclose(rho, cone.d_min) | np.isclose(rho, cone.d_max))
    cos_angle = vertices @ cone.direction / (rho * np.linalg.norm(cone.direction))
    assert np.all(np.arccos(np.clip(cos_angle, -1, 1)) <= cone.half_angle + 1e-6)
    assert faces.max() < len(vertices) and faces.shape[1] == 3


def test_pose_in_plane_points_y_along_the_heading():
    plane = WorkPlane(
        origin=np.array([0.6, 0.0, 1.0]),
        x_axis=np.array([0.0, 1.0, 0.0]),
        y_axis=np.array([-1.0, 0.0, 0.0]),
    )
    transform = geometry.pose_in_plane(plane, 0.1, 0.2, 0.5)
    rotation = transform[:3, :3]
    assert np.allclose(rotation.T @ rotation, np.eye(3)) and np.linalg.det(rotation) > 0
    assert np.allclose(rotation[:, 1], math.cos(0.5) * plane.x_axis + math.sin(0.5) * plane.y_axis)
    assert np.allclose(rotation[:, 2], plane.normal)
    assert np.allclose(transform[:3, 3], [0.6 - 0.2, 0.1, 1.0])


def test_subsampling_keeps_first_and_last_tick_at_the_frame_rate():
    times = 0.002 * np.arange(1001)
    indices = geometry.subsample_indices(times, 30.0)
    assert indices[0] == 0 and indices[-1] == 1000
    assert np.allclose(np.diff(times[indices])[:-1], 1 / 30, atol=0.002)
    with pytest.raises(InvalidParameter, match=r"fps = 0.0: expected a positive frame rate"):
        geometry.subsample_indices(times, 0.0)


def test_missing_meshcat_raises_a_dualnav_error(monkeypatch, run):
    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(DualnavError, match=r"the meshcat viewer needs the meshcat package"):
        mv.LiveViewer(run.controller.robot)


def test_a_server_that_does_not_start_raises_a_dualnav_error(monkeypatch, run):
    import meshcat

    def fail(*args, **kwargs):
        raise RuntimeError("the meshcat server process exited prematurely with exit code 1")

    monkeypatch.setattr(meshcat, "Visualizer", fail)
    with pytest.raises(DualnavError, match=r"could not start the meshcat server on 127\.0\.0\.1"):
        mv.LiveViewer(run.controller.robot)


def test_live_viewer_serves_on_loopback_and_checks_q(run):
    with mv.LiveViewer(run.controller.robot) as viewer:
        assert viewer.url.startswith("http://127.0.0.1:")
        with pytest.raises(InvalidParameter, match=r"q has shape \(3,\): expected"):
            viewer.display(np.zeros(3))
        viewer.draw_scene(run)
        commands = _commands(viewer.static_html())
        goal = next(
            c
            for c in commands
            if c["type"] == "set_transform" and c["path"] == "/meshcat/dualnav/goals/right"
        )
        expected = geometry.pose_in_plane(run.controller.plane, *run.ticks[-1].hand_goals[1])
        assert np.allclose(np.reshape(goal["matrix"], (4, 4)).T, expected, atol=1e-6)
        viewer.draw_scene(run.controller)
        viewer.play(run, realtime=False)
        process = viewer.vis.window.server_proc
    assert process.poll() is not None  # close() stopped the server


def test_follow_shows_each_tick_while_the_run_is_computed(run):
    scenario = run.controller.scenario
    with mv.LiveViewer(run.controller.robot) as viewer:
        shown: list[np.ndarray] = []
        display = viewer.display

        def record(q, target=None):
            shown.append(np.array(q))
            display(q, target)

        viewer.display = record
        viewer.follow_fps = 1e9  # every tick (30 frames per second by default)
        live = simulate_robot(scenario, run.controller.robot, duration=0.02, on_tick=viewer.follow)
        assert viewer._controller is live.controller  # its scene was drawn on the first tick
        commands = _commands(viewer.static_html())
    assert len(live.ticks) == 11
    # draw_scene shows the start once, then one frame per tick, in order
    assert len(shown) == len(live.ticks) + 1
    assert all(np.array_equal(a, t.q) for a, t in zip(shown[1:], live.ticks, strict=True))
    assert any(c["path"] == "/meshcat/dualnav/goals/left" for c in commands)


def test_animation_moves_the_sectors_with_their_hand_frames(run):
    ctrl = run.controller
    with mv.LiveViewer(ctrl.robot) as viewer:
        viewer.draw_scene(run)
        animation = viewer.animation(run, fps=30.0)
    indices = geometry.subsample_indices(run.times, 30.0)
    for hand in ctrl.hands:
        clip = next(
            c
            for p, c in animation.clips.items()
            if p.lower() == f"/meshcat/dualnav/hands/{hand.name}"
        )
        keys = clip.tracks["position"]
        assert keys.frames == list(range(len(indices)))
        for k, i in enumerate(indices):
            ctrl.configuration.update(run.ticks[i].q)
            assert np.allclose(keys.values[k], ctrl.configuration.get_frame_position(hand.frame))


def test_page_holds_the_scene_and_one_key_per_frame(run, tmp_path):
    path = mv.record_animation(run, tmp_path / "animation.html", fps=30.0)
    commands = _commands(path.read_text(encoding="utf-8"))
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for expected in (
        "/meshcat/dualnav/work_plane",
        "/meshcat/dualnav/goals/left/arrow",
        "/meshcat/dualnav/obstacles/0",
        "/meshcat/dualnav/paths/right",
        "/meshcat/dualnav/hands/left/thumb/sector",
    ):
        assert expected in objects
    assert sum(p.startswith("/meshcat/pinocchio/visuals/") for p in objects) == len(
        run.controller.robot.visual_model.geometryObjects
    )
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    n_frames = len(geometry.subsample_indices(run.times, 30.0))
    goal_keys = clips["/meshcat/dualnav/goals/right"]["tracks"][0]["keys"]
    assert len(goal_keys) == n_frames and all(c["fps"] == 30.0 for c in clips.values())


def _render(html: Path, out: Path) -> np.ndarray:
    from matplotlib.image import imread

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.fail("chromium is not installed: `apt-get install -y chromium` (.ci/run does it)")
    # Headless Chromium occasionally hangs at start-up on a loaded machine: one more try in
    # a fresh profile, and every process of a hung try killed (its children too).
    for attempt in range(2):
        with tempfile.TemporaryDirectory() as profile:
            proc = subprocess.Popen(
                [
                    chromium,
                    *CHROMIUM_FLAGS,
                    f"--user-data-dir={profile}",
                    f"--screenshot={out}",
                    html.as_uri(),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            try:
                code = proc.wait(timeout=90)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                if attempt == 0:
                    continue
                pytest.fail("chromium did not finish the screenshot in 90 s, twice")
            assert code == 0, f"chromium exited with status {code}"
            break
    return imread(out)[:, :, :3]


def _figures(image: np.ndarray) -> dict[str, float]:
    """Fractions of pixels: off the background, arm blue, dark grey (the URDF materials)."""
    from matplotlib.colors import rgb_to_hsv

    image = image[24:]  # below meshcat's black "Open Controls" bar
    hsv = rgb_to_hsv(np.clip(image, 0, 1))
    hue, saturation, value = 360.0 * hsv[..., 0], hsv[..., 1], hsv[..., 2]
    return {
        "off": float((np.max(np.abs(image - np.array(mv.BACKGROUND_RGB)), axis=2) > 0.04).mean()),
        "blue": float(
            (
                (hue > ARM_HUE_DEG[0]) & (hue < ARM_HUE_DEG[1]) & (saturation > 0.5) & (value > 0.3)
            ).mean()
        ),
        "dark": float(((saturation < 0.25) & (value < 0.4)).mean()),
    }


def test_chromium_renders_the_robot_not_a_blank_page(run, tmp_path):
    page = mv.record_animation(run, tmp_path / "animation.html")
    with mv.LiveViewer(run.controller.robot) as viewer:  # control: same scene, robot hidden
        viewer.draw_scene(run)
        viewer.frame_camera([run.ticks[0].q, run.ticks[-1].q])
        viewer.vis["pinocchio"].set_property("visible", False)
        control = tmp_path / "control.html"
        control.write_text(viewer.static_html(), encoding="utf-8")
    image = _render(page, tmp_path / "robot.png")
    assert image.shape == (600, 800, 3)
    robot = _figures(image)
    empty = _figures(_render(control, tmp_path / "control.png"))
    print(f"robot page {robot}, control {empty}")
    assert robot["off"] > 0.2 and robot["off"] > empty["off"] + 0.1
    assert robot["blue"] > 0.01 and empty["blue"] < 0.001
    assert robot["dark"] > 0.01 and empty["dark"] < 0.001
