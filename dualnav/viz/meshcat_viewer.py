r"""The robot in meshcat: a live viewer and a self-contained animation page (``animation.html``).

The scene adds to the robot what the controller sees (EQUATIONS.md §D.1): the work plane,
each hand's goal lifted into 3-D as :math:`o_w + x\,e_x + y\,e_y` with its heading
:math:`\cos\theta\,e_x + \sin\theta\,e_y`, the circular obstacles as cylinders standing on the
plane (§A.5), and each fingertip's allowed set (§B.3 annular wedge in the finger plane, §D.4
spherical-shell cone) attached to its hand frame. meshcat is imported only when a viewer is
made; everything runs headless and offline (the server listens on 127.0.0.1 only).
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import DualnavError, InvalidParameter
from dualnav.kinematics import Configuration
from dualnav.viz.scene_geometry import (
    cone_mesh,
    plane_point,
    pose_in_plane,
    ribbon_mesh,
    sector_mesh,
    subsample_indices,
)

FloatArray = NDArray[np.float64]

BACKGROUND_RGB = (0.97, 0.97, 0.97)  # uniform page background, [0, 1] per channel
GOAL_COLORS = (0x2CA02C, 0xC83CC8)  # per hand: green, magenta (not robot material colours)
SECTOR_COLOR = 0x00B4D8
OBSTACLE_COLOR = 0x6A3D9A
PLANE_COLOR = 0xB0B8C8
CAMERA_FOV_DEG = 40.0  # vertical field of view of the default camera [deg]
VIEW_DIRECTION = (1.0, 0.15, 0.8)  # from the scene centre towards the camera, world frame
_ROOT = "dualnav"


def _meshcat() -> Any:
    """Import meshcat and Pinocchio's visualizer, or raise a :class:`DualnavError`."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:
        raise DualnavError(
            f"the meshcat viewer needs the meshcat package ({exc}); install it "
            "with `pip install dualnav[viz]` or `pip install meshcat`"
        ) from exc
    return meshcat, MeshcatVisualizer


def _translation(p: FloatArray) -> FloatArray:
    transform = np.eye(4)
    transform[:3, 3] = p
    return transform


class LiveViewer:
    """The robot in a local meshcat server, with the controller's scene drawn on request.

    Args:
        robot: a loaded :class:`~dualnav.robot_models.Robot`.
        open_browser: open the viewer's page in a browser.

    Attributes:
        vis: the root ``meshcat.Visualizer``.
        visualizer: the ``pinocchio.visualize.MeshcatVisualizer`` holding the robot.

    Raises:
        DualnavError: meshcat is missing or its server does not start.
    """

    def __init__(self, robot: Any, open_browser: bool = False) -> None:
        meshcat, visualizer_class = _meshcat()
        self.meshcat = meshcat
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
                self.vis = meshcat.Visualizer()
        except Exception as exc:
            raise DualnavError(
                f"could not start the meshcat server on 127.0.0.1 ({exc}); "
                "check that local TCP ports 6000-7000+ can be opened"
            ) from exc
        self.robot = robot
        self.visualizer = visualizer_class(robot.model, robot.collision_model, robot.visual_model)
        self.visualizer.initViewer(viewer=self.vis, open=open_browser)
        self.visualizer.loadViewerModel(rootNodeName="pinocchio")
        self._data = robot.model.createData()
        self._configuration = Configuration(robot.model)
        self._controller: Any = None
        self._scene_points: list[FloatArray] = []  # (k, 3) blocks the camera should frame
        self.follow_fps = 30.0  # frames per second [1/s] shown by follow()
        self._last_frame = -math.inf
        self.vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
        self.vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
        self.vis["/Cameras/default/rotated/<object>"].set_property("fov", CAMERA_FOV_DEG)
        self.vis["/Axes"].set_property("visible", False)
        self.vis["/Grid"].set_property("visible", False)  # the work plane is the reference
        self.display(robot.q_neutral)
        self.frame_camera([robot.q_neutral], whole_robot=True)

    @property
    def url(self) -> str:
        """The page of the live viewer (``http://127.0.0.1:<port>/static/``)."""
        return str(self.vis.url())

    def display(self, q: FloatArray, target: Any = None) -> None:
        """Show configuration ``q`` ``(nq,)``; moves the finger sectors with their hands."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.model.nq,):
            raise InvalidParameter(f"q has shape {q.shape}: expected ({self.robot.model.nq},)")
        target = self.vis if target is None else target
        self.visualizer.viewer = target
        try:
            self.visualizer.display(q)
        finally:
            self.visualizer.viewer = self.vis
        if self._controller is not None:
            config = self._configuration
            config.update_placements(q)
            for hand in self._controller.hands:
                transform = np.eye(4)
                transform[:3, :3] = config.get_frame_rotation(hand.frame)
                transform[:3, 3] = config.get_frame_position(hand.frame)
                target[f"{_ROOT}/hands/{hand.name}"].set_transform(transform)

    def show_goals(self, goals: FloatArray, target: Any = None) -> None:
        """Place the hands' goal arrows at work-plane poses ``(H, 3)`` ``(x, y, theta)``."""
        if self._controller is None:
            raise DualnavError("show_goals: no scene yet; call draw_scene(run) first")
        goals = np.asarray(goals, float)
        hands = self._controller.hands
        if goals.shape != (len(hands), 3):
            raise InvalidParameter(f"goals have shape {goals.shape}: expected ({len(hands)}, 3)")
        target = self.vis if target is None else target
        plane = self._controller.plane
        for hand, goal in zip(hands, goals, strict=True):
            target[f"{_ROOT}/goals/{hand.name}"].set_transform(pose_in_plane(plane, *goal))

    def draw_scene(self, run_or_controller: Any) -> None:
        """Draw the work plane, goals, obstacles and finger sectors of a run or controller.

        With a run, also the hands' paths, and the goals and robot of its last tick. Aims
        the camera at the robot and the scene (:meth:`frame_camera`).
        """
        g = self.meshcat.geometry
        run = run_or_controller if hasattr(run_or_controller, "ticks") else None
        ctrl = run.controller if run is not None else run_or_controller
        self._controller = ctrl
        plane = ctrl.plane
        self.vis[_ROOT].delete()
        goals = (
            run.ticks[-1].hand_goals if run is not None and run.ticks else _controller_goals(ctrl)
        )
        states = (
            np.array([t.hand_states for t in run.ticks]).reshape(-1, 3)
            if run is not None and run.ticks
            else ctrl.hand_states0
        )
        obstacles = list(ctrl.scenario.obstacles)
        xy = np.vstack(
            [states[:, :2], goals[:, :2]]
            + [o.center + o.radius * np.array([[1, 1], [-1, -1]]) for o in obstacles]
        )
        low, high = xy.min(axis=0) - 0.08, xy.max(axis=0) + 0.08
        size, middle = high - low, (high + low) / 2
        corners = np.array([[low[0], low[1]], [low[0], high[1]], [high[0], low[1]], high])
        self._scene_points = [np.array([plane_point(plane, c) for c in corners])]
        self._scene_points += [
            plane_point(plane, o.center) + 0.1 * np.outer([0, 1], plane.normal) for o in obstacles
        ]
        self.vis[f"{_ROOT}/work_plane"].set_object(
            g.Box([float(size[0]), float(size[1]), 0.002]),
            g.MeshLambertMaterial(color=PLANE_COLOR, opacity=0.35),
        )
        transform = pose_in_plane(plane, float(middle[0]), float(middle[1]), math.pi / 2)
        transform[:3, 3] -= 0.002 * plane.normal  # just below the plane: paths and goals show
        self.vis[f"{_ROOT}/work_plane"].set_transform(transform)
        for i, hand in enumerate(ctrl.hands):
            color = GOAL_COLORS[i % len(GOAL_COLORS)]
            node = self.vis[f"{_ROOT}/goals/{hand.name}"]
            node["ball"].set_object(g.Sphere(0.015), g.MeshLambertMaterial(color=color))
            node["arrow"].set_object(
                g.Cylinder(0.08, radiusTop=0.0, radiusBottom=0.015),
                g.MeshLambertMaterial(color=color),
            )
            node["arrow"].set_transform(_translation(np.array([0.0, 0.04, 0.0])))
            if run is not None and len(run.ticks) > 1:  # the hand's path in the plane
                step = max(1, len(run.ticks) // 400)
                path = np.array(
                    [plane_point(plane, t.hand_states[i]) for t in run.ticks[::step]]
                    + [plane_point(plane, run.ticks[-1].hand_states[i])]
                )
                self.vis[f"{_ROOT}/paths/{hand.name}"].set_object(
                    g.TriangularMeshGeometry(*ribbon_mesh(path, plane.normal, 0.004)),
                    g.MeshBasicMaterial(color=color),
                )
        self.show_goals(goals)
        for k, obstacle in enumerate(obstacles):
            height = 0.1
            node = self.vis[f"{_ROOT}/obstacles/{k}"]
            node.set_object(
                g.Cylinder(height, float(obstacle.radius)),
                g.MeshLambertMaterial(color=OBSTACLE_COLOR, opacity=0.8),
            )
            cx, cy = obstacle.center
            transform = pose_in_plane(plane, float(cx), float(cy), 0.0)
            transform[:3, :3] = transform[:3, :3] @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
            transform[:3, 3] += 0.5 * height * plane.normal  # the cylinder's axis is its y
            node.set_transform(transform)
        sector_material = g.MeshLambertMaterial(color=SECTOR_COLOR, opacity=0.6)
        for finger in ctrl.fingers:
            hand = next(h for h in ctrl.hands if h.name == finger.hand)
            if hand.finger_model == "3d":
                vertices, faces = cone_mesh(finger.sector)
                goal = finger.goal
            else:
                vertices, faces = sector_mesh(
                    finger.sector, hand.finger_plane_x, hand.finger_plane_y
                )
                goal = finger.goal[0] * hand.finger_plane_x + finger.goal[1] * hand.finger_plane_y
            node = self.vis[f"{_ROOT}/hands/{hand.name}/{finger.name}"]
            node["sector"].set_object(g.TriangularMeshGeometry(vertices, faces), sector_material)
            if finger.commanded:
                node["goal"].set_object(g.Sphere(0.004), g.MeshLambertMaterial(color=0x000000))
                node["goal"].set_transform(_translation(goal))
        q = run.ticks[-1].q if run is not None and run.ticks else ctrl.q0
        self.display(q)
        self.frame_camera([ctrl.q0, q])

    def look_at(self, target: FloatArray, eye: FloatArray) -> None:
        """Point the default camera from ``eye`` at ``target`` (world frame [m], ``(3,)``).

        meshcat 0.3's orbit controls always look at the page's origin, whatever the
        ``/Cameras/default`` transform, so the scene (``/meshcat`` and the grid) is shifted
        by ``-target`` and the camera sits at ``eye - target``; the user still orbits
        about ``target``.
        """
        target, eye = np.asarray(target, float), np.asarray(eye, float)
        offset = eye - target
        self.vis.set_transform(_translation(-target))
        self.vis["/Grid"].set_transform(_translation(-target))
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        # the camera lives in a Y-up frame rotated by +90 deg about x: world (x, y, z) is (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
        )

    def frame_camera(
        self, configurations: list[FloatArray], whole_robot: bool = False, aspect: float = 4.0 / 3.0
    ) -> None:
        r"""Aim the camera so the robot above its hands (or all of it) and the scene fill the view.

        The camera looks along ``-VIEW_DIRECTION`` at the centre of the bounding box of the
        points; its distance is the smallest :math:`D` with every point inside the view
        cone, :math:`|p \cdot r| \le (D - p \cdot b)\tan h_x` and likewise up, for the
        camera's right, up and backward axes :math:`r, u, b` and half angles :math:`h`.

        Args:
            configurations: the robot configurations to frame, each ``(nq,)``.
            whole_robot: frame every visual geometry, also below the arms' lowest point.
            aspect: expected page width / height.
        """
        import pinocchio as pin

        model, visual = self.robot.model, self.robot.visual_model
        moving = {
            model.getJointId(j)
            for h in self.robot.description.hands
            for j in (*h.arm_joints, *(k for f in h.fingers for k in f.joints))
        }
        is_arm = np.array([g.parentJoint in moving for g in visual.geometryObjects])
        corners = [_local_corners(g) for g in visual.geometryObjects]
        visual_data = visual.createData()
        points: list[FloatArray] = []
        arm_points: list[FloatArray] = []
        for q in configurations:
            pin.forwardKinematics(model, self._data, np.asarray(q, float))
            pin.updateGeometryPlacements(model, self._data, visual, visual_data)
            for c, m, arm in zip(corners, visual_data.oMg, is_arm, strict=True):
                (arm_points if arm else points).append(c @ m.rotation.T + m.translation)
        if arm_points and not whole_robot:  # the body from the lowest hand point up
            floor = min(float(p[:, 2].min()) for p in arm_points) - 0.05
            points = [p[p[:, 2] >= floor] for p in points]
        points += arm_points
        points += self._scene_points
        cloud = np.vstack(points)
        center = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
        back = np.array(VIEW_DIRECTION) / np.linalg.norm(VIEW_DIRECTION)
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
        tan_y = math.tan(math.radians(CAMERA_FOV_DEG) / 2)
        relative = cloud - center
        depth = relative @ back
        distance = float(
            np.max(
                np.maximum(
                    depth + np.abs(relative @ right) / (tan_y * aspect),
                    depth + np.abs(relative @ up) / tan_y,
                )
            )
        )
        self.look_at(center, center + back * max(1.08 * distance, 0.2))

    def follow(self, controller: Any, tick: Any) -> None:
        """Show a tick while the controller runs, at most :attr:`follow_fps` frames per second.

        Pass it as ``on_tick`` to :func:`~dualnav.control.robot_run.simulate_robot`, or call
        it from your own loop: the first call draws the controller's scene.
        """
        if self._controller is not controller:
            self.draw_scene(controller)
            self._last_frame = -math.inf
        now = time.perf_counter()
        if now - self._last_frame < 1.0 / self.follow_fps:
            return
        self._last_frame = now
        self.display(tick.q)
        self.show_goals(tick.hand_goals)

    def play(self, run: Any, realtime: bool = True, fps: float = 30.0) -> None:
        """Show a recorded run's ticks in sequence, subsampled to ``fps`` [1/s].

        Draws the run's scene first unless :meth:`draw_scene` was given this run's controller.
        """
        if self._controller is not run.controller:
            self.draw_scene(run)
        start = time.perf_counter()
        for i in subsample_indices(run.times, fps):
            tick = run.ticks[i]
            if realtime:
                due = float(run.times[i] - run.times[0])
                time.sleep(max(0.0, due - (time.perf_counter() - start)))
            self.display(tick.q)
            self.show_goals(tick.hand_goals)

    def animation(self, run: Any, fps: float = 30.0) -> Any:
        """The recorded ticks of ``run`` as a ``meshcat.animation.Animation`` at ``fps`` [1/s].

        Frame ``k`` holds tick :func:`subsample_indices` ``[k]``: the robot, the finger
        sectors on their hands and the hands' goals (a follower's goal moves).
        """
        animation = self.meshcat.animation.Animation(default_framerate=fps)
        for frame_index, i in enumerate(subsample_indices(run.times, fps)):
            tick = run.ticks[i]
            with animation.at_frame(self.vis, frame_index) as frame:
                self.display(tick.q, target=frame)
                if self._controller is not None:
                    self.show_goals(tick.hand_goals, target=frame)
        return animation

    def static_html(self) -> str:
        """The scene (and any animation) as one self-contained HTML page."""
        return str(self.vis.static_html())

    def close(self) -> None:
        """Stop this viewer's meshcat server process and close its socket."""
        window = self.vis.window
        process = getattr(window, "server_proc", None)
        if process is not None and process.poll() is None:
            process.kill()
            process.wait()
        window.zmq_socket.close(linger=0)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _local_corners(geometry_object: Any) -> FloatArray:
    """The 8 corners ``(8, 3)`` of a geometry's scaled local bounding box [m]."""
    shape = geometry_object.geometry
    try:
        shape.computeLocalAABB()
        box = shape.aabb_local
        low, high = np.asarray(box.min_, float), np.asarray(box.max_, float)
    except (AttributeError, RuntimeError):  # a shape without a box: its origin only
        low = high = np.zeros(3)
    scale = np.asarray(geometry_object.meshScale, float)
    grid = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    return (low + grid * (high - low)) * scale


def _controller_goals(ctrl: Any) -> FloatArray:
    """Each hand's goal ``(H, 3)`` at the controller's start (a follower's moves later)."""
    states = ctrl.hand_states0
    if ctrl.hand_law == "dynamic":
        return np.asarray(ctrl.hand_nav.goals, float)
    return np.array([ctrl.hand_nav.goal(i, states) for i in range(len(ctrl.hands))])


def record_animation(run: Any, path: Path | str, fps: float = 30.0) -> Path:
    """Write ``run`` as a self-contained, offline HTML page with the scene and its animation.

    Args:
        run: a :class:`~dualnav.control.robot_run.RobotRun` with at least one tick.
        path: the ``.html`` file to write.
        fps: frame rate [1/s]; the ticks are subsampled to it.

    Returns:
        the written path.

    Raises:
        InvalidParameter: the run has no ticks or ``fps`` is not positive.
        DualnavError: meshcat is missing or its server does not start.
    """
    if not run.ticks:
        raise InvalidParameter("run has no ticks: expected at least one to animate")
    subsample_indices(run.times, fps)  # check fps before starting a server
    path = Path(path)
    with LiveViewer(run.controller.robot) as viewer:
        viewer.draw_scene(run)
        samples = np.unique(np.linspace(0, len(run.ticks) - 1, 6).astype(int))
        viewer.frame_camera([run.ticks[i].q for i in samples])
        animation = viewer.animation(run, fps)
        viewer.vis.set_animation(animation, play=True, repetitions=1)
        path.write_text(viewer.static_html(), encoding="utf-8")
    return path
