"""Headless MuJoCo rendering of an episode: traversability-coloured terrain, targets, trails."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np

from testbed.controllers import load_controller
from testbed.episode import run_episode
from testbed.errors import TestbedError
from testbed.plots import ROBOT_COLOURS
from testbed.scenario import COORDINATE_MAX_M, load_scenario
from testbed.world import World, build_world

MAX_PIXELS = 8192  # largest video side [px]
MAX_FPS = 240  # frames per second of video
MAX_FRAMES = 200_000  # frames in one video
_TRAVERSABLE_RGB = (196, 160, 122)  # sand [0-255]
_OBSTACLE_RGB = (70, 45, 40)  # dark rock [0-255]
_TRAIL_EVERY_S = 0.5  # spacing of trail points [s]
_TRAIL_WIDTH_M = {"chase": 0.12, "top": 0.4}  # trail line width per camera [m]
_TRAIL_MAX_POINTS = 120  # the trail is thinned to at most this many points per robot [-]
_TARGET_MARK_M = 0.6  # radius of the drawn target markers (the tolerance is smaller) [m]
_TRAIL_LIFT_M = 0.15  # trail height above the robots' contact points [m]


class HistoryError(TestbedError):
    """A stored history cannot be replayed on this scenario."""


def _rgb(name: str) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgba

    return to_rgba(name)


def render_model(world: World) -> mujoco.MjModel:
    """The world's model with the terrain textured by traversability (one texel per cell)."""
    spec = world._make_spec()
    trav = world.tmap.traversable
    ny, nx = trav.shape
    img = np.where(trav[..., None], np.array(_TRAVERSABLE_RGB, np.uint8),
                   np.array(_OBSTACLE_RGB, np.uint8)).astype(np.uint8)
    # slope shading so that relief shows, darker where steeper
    slope = np.nan_to_num(world.tmap.slope_deg, nan=90.0)
    shade = 1.0 - 0.35 * np.clip(slope / (2 * world.tmap.max_slope_deg), 0, 1)
    img = (img * shade[..., None]).astype(np.uint8)
    tex = spec.add_texture(name="traversability", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           width=nx, height=ny, nchannel=3)
    tex.data = np.ascontiguousarray(img[::-1]).tobytes()  # texture rows run from the top (+y)
    mat = spec.material("terrain_mat")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "traversability"
    mat.texrepeat = [1.0, 1.0]
    mat.texuniform = False
    for i in range(world.n_robots):  # bigger target markers, so that they show from above
        site = spec.site(f"target{i}")
        site.size = [max(_TARGET_MARK_M, site.size[0]), 0.05, 0]
    return spec.compile()


def load_history(path: Path, world: World) -> dict[str, np.ndarray]:
    """A history.npz from `evaluate`, checked against the world (values as float64)."""
    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
    except FileNotFoundError:
        raise HistoryError(f"{path}: history file not found") from None
    except OSError as exc:
        raise HistoryError(f"{path}: cannot read the history ({exc.strerror or exc})") from None
    if magic != b"PK\x03\x04":
        raise HistoryError(f"{path}: not a .npz archive (a history.npz from testbed.evaluate)")
    try:
        with np.load(path, allow_pickle=False) as data:
            hist = {k: data[k] for k in ("t", "robot_pos", "box_pos", "box_quat")}
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise HistoryError(f"{path}: not a history.npz from testbed.evaluate ({exc})") from None
    for key, value in hist.items():
        if value.dtype.kind not in "iuf":  # not bool, complex, time, text or objects
            raise HistoryError(f"{path}: '{key}' must hold real numbers, got {value.dtype}")
    hist = {k: v.astype(np.float64) for k, v in hist.items()}
    if hist["robot_pos"].ndim != 3 or hist["robot_pos"].shape[1] != world.n_robots:
        raise HistoryError(f"{path}: history has {hist['robot_pos'].shape[1:2]} robots, the "
                           f"scenario {world.n_robots}")
    n = hist["t"].shape[0] if hist["t"].ndim == 1 else -1
    shapes = {"t": (n,), "robot_pos": (n, world.n_robots, 3), "box_pos": (n, 3),
              "box_quat": (n, 4)}
    for key, shape in shapes.items():
        if n < 1 or hist[key].shape != shape:
            raise HistoryError(f"{path}: '{key}' has shape {hist[key].shape}, expected {shape} "
                               f"(one row per sample, at least one sample)")
        if not np.isfinite(hist[key]).all():
            raise HistoryError(f"{path}: '{key}' must hold finite numbers")
    if (np.diff(hist["t"]) <= 0).any():
        raise HistoryError(f"{path}: sample times 't' must increase")
    if max(np.abs(hist["robot_pos"]).max(), np.abs(hist["box_pos"]).max()) > COORDINATE_MAX_M:
        raise HistoryError(f"{path}: positions beyond +-{COORDINATE_MAX_M:g} m")
    norm = np.linalg.norm(hist["box_quat"], axis=1)
    if (norm < 1e-6).any():
        raise HistoryError(f"{path}: 'box_quat' holds a zero quaternion")
    hist["box_quat"] = hist["box_quat"] / norm[:, None]
    return hist


def frame_samples(t: np.ndarray, fps: int, speed: float, max_seconds: float | None
                  ) -> np.ndarray:
    """The history sample shown in each video frame: frame i shows simulated time
    ``t[0] + i * speed / fps`` (the latest sample at or before it), up to the end of the
    history or ``max_seconds`` after its start. A slow ``speed`` repeats samples.

    Raises:
        TestbedError: If that makes more than MAX_FRAMES frames.
    """
    span = float(t[-1] - t[0])
    if max_seconds is not None:
        span = min(span, max_seconds)
    n = int(math.floor(span * fps / speed + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise TestbedError(f"{span:g} s at --speed {speed:g} and --fps {fps} is {n:,} frames "
                           f"(at most {MAX_FRAMES:,}): raise --speed or lower --max-seconds")
    times = t[0] + np.arange(n) * (speed / fps)
    return np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, t.size - 1)


def simulate_history(world: World, controller: str | None, physics: str) -> dict[str, np.ndarray]:
    """Run the episode and keep what rendering needs."""
    ctrl, _ = load_controller(controller)
    r = run_episode(world, ctrl, physics)
    return {"t": r.t, "robot_pos": r.robot_pos, "box_pos": r.box_pos, "box_quat": r.box_quat}


def _add_trail(scene: mujoco.MjvScene, pts: np.ndarray, rgba: np.ndarray, width: float) -> None:
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba.astype(np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width / 2, a, b)
        scene.ngeom += 1


def frames(world: World, hist: dict[str, np.ndarray], camera: str, fps: int, speed: float,
           max_seconds: float | None, width: int, height: int) -> Iterator[np.ndarray]:
    """Rendered RGB frames (height, width, 3) of a history, one every speed / fps seconds."""
    model = render_model(world)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    qadr = int(model.joint("box_joint").qposadr[0])
    t = hist["t"]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    trail_stride = max(1, int(round(_TRAIL_EVERY_S / dt)))
    colours = [np.array(_rgb(ROBOT_COLOURS[i % len(ROBOT_COLOURS)]))
               for i in range(world.n_robots)]
    try:
        renderer = mujoco.Renderer(model, height, width)
    except mujoco.FatalError as exc:
        raise TestbedError(f"cannot render {width} x {height} px here ({exc})") from None
    with renderer:
        for k in frame_samples(t, fps, speed, max_seconds):
            data.qpos[qadr:qadr + 3] = hist["box_pos"][k]
            data.qpos[qadr + 3:qadr + 7] = hist["box_quat"][k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            stride_k = max(trail_stride, -(-k // _TRAIL_MAX_POINTS))  # software GL: few geoms
            past = hist["robot_pos"][:k + 1:stride_k].copy()
            past = np.concatenate([past, hist["robot_pos"][k:k + 1]], axis=0)
            past[..., 2] += _TRAIL_LIFT_M
            for i in range(world.n_robots):
                _add_trail(renderer.scene, past[:, i], colours[i], _TRAIL_WIDTH_M[camera])
            yield renderer.render().copy()


def render_video(scenario: Path, out: Path, controller: str | None = None,
                 history: Path | None = None, physics: str = "mujoco", camera: str = "chase",
                 fps: int = 20, speed: float = 4.0, max_seconds: float | None = None,
                 width: int = 960, height: int = 544) -> int:
    """Render an episode of a scenario to an mp4 (h264 via imageio-ffmpeg).

    Returns:
        The number of frames written.
    """
    import imageio.v2 as imageio
    from tqdm import tqdm

    if not (0 < fps <= MAX_FPS and math.isfinite(speed) and speed > 0):
        raise TestbedError(f"--fps must be 1 to {MAX_FPS} and --speed finite and positive")
    if not (16 <= width <= MAX_PIXELS and 16 <= height <= MAX_PIXELS) or width % 2 or height % 2:
        raise TestbedError(f"the video size must be even, 16 to {MAX_PIXELS} px a side (H.264), "
                           f"got {width} x {height}")
    if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds > 0):
        raise TestbedError(f"--max-seconds must be finite and positive, got {max_seconds}")
    world = build_world(load_scenario(scenario))
    hist = load_history(history, world) if history else simulate_history(world, controller,
                                                                         physics)
    out.parent.mkdir(parents=True, exist_ok=True)
    n_total = frame_samples(hist["t"], fps, speed, max_seconds).size
    count = 0
    # H.264 (4:2:0) needs even sides; nothing is resized
    with imageio.get_writer(out, fps=fps, codec="libx264", quality=7,
                            macro_block_size=2) as writer:
        for frame in tqdm(frames(world, hist, camera, fps, speed, max_seconds, width, height),
                          total=n_total, unit="frame", desc="rendering", file=sys.stderr):
            writer.append_data(frame)
            count += 1
    return count
