"""Headless MuJoCo rendering of an episode: traversability-coloured terrain, targets, trails."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np

from testbed.control.base import Controller
from testbed.episodes.faults import Fault
from testbed.episodes.runner import run_episode
from testbed.errors import HistoryError, TestbedError
from testbed.results.maps import ROBOT_COLOURS
from testbed.scenario._fields import COORDINATE_MAX_M
from testbed.sim.physics.mujoco import set_box_pose
from testbed.sim.world import HFIELD_BASE_M, World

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


def _rgb(name: str) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgba

    return to_rgba(name)


_SKY_RGB = ((0.80, 0.66, 0.52), (0.42, 0.36, 0.33))  # Martian haze at the horizon, zenith
_BEYOND_RGBA = (0.52, 0.40, 0.31, 1.0)  # the plain beyond the map's edge
_BEACON_HEIGHT_M = 3.0  # target beacons: tall, so that they show from afar


def render_model(world: World) -> mujoco.MjModel:
    """The world's model dressed for video: terrain textured by traversability (one texel a
    cell), a sky, a plain beyond the map's edge (not a black void), and the targets marked
    by discs and tall beacons. Only visual geoms are added: nothing the physics sees."""
    spec = world.make_spec()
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
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=_SKY_RGB[0],
                     rgb2=_SKY_RGB[1], width=256, height=256)
    xmax, ymax = world.elevation.extent
    zmin = float(np.nanmin(world.ground.elevation))
    side = 20.0 * max(xmax, ymax, 50.0)
    # at the foot of the heightfield's slab: the map stands on the plain like a low mesa, and
    # no surface of the two is close enough to the other to flicker
    spec.worldbody.add_geom(name="beyond_map", type=mujoco.mjtGeom.mjGEOM_PLANE,
                            pos=[xmax / 2, ymax / 2, zmin - 0.95 * HFIELD_BASE_M],
                            size=[side, side, 1.0], rgba=_BEYOND_RGBA, contype=0,
                            conaffinity=0, group=1)
    # a shadow map stretched over the plain as well shows as speckle on it; the terrain's
    # texture is shaded by slope instead
    spec.light("sun").castshadow = False
    for i in range(world.n_robots):  # bigger target markers, so that they show from above
        site = spec.site(f"target{i}")
        site.size = [max(_TARGET_MARK_M, site.size[0]), 0.05, 0]
        x, y, z = site.pos
        spec.worldbody.add_site(name=f"beacon{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                pos=[x, y, z + _BEACON_HEIGHT_M / 2],
                                size=[0.12, _BEACON_HEIGHT_M / 2, 0],
                                rgba=[0.1, 0.9, 0.2, 0.55], group=1)
    return spec.compile()


def _fovy_rad(model: mujoco.MjModel) -> float:
    return math.radians(float(model.vis.global_.fovy))


class CameraPath:
    """Where the free camera looks in each frame: the team and its targets in view.

    ``chase``: from behind the team, along the way from the team to its targets (smoothed,
    and held when the team is close to them), far enough back and high enough that both are
    in the picture. ``top``: straight down on the region the whole episode uses, fixed.
    """

    def __init__(self, kind: str, model: mujoco.MjModel, hist: dict[str, np.ndarray],
                 goals: np.ndarray, aspect: float) -> None:
        self.kind = kind
        self.goal = goals.mean(axis=0)
        self.fovy = _fovy_rad(model)
        self.aspect = aspect
        self._azimuth: float | None = None
        pts = np.concatenate([hist["robot_pos"][..., :2].reshape(-1, 2), goals])
        pad = 4.0 + 0.12 * float((pts.max(axis=0) - pts.min(axis=0)).max())
        lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        self.top_centre = (lo + hi) / 2
        half_h = max((hi - lo)[1], (hi - lo)[0] / aspect) / 2
        self.top_distance = 1.08 * half_h / math.tan(self.fovy / 2)
        self.z = float(np.mean(hist["robot_pos"][..., 2]))

    def update(self, cam: mujoco.MjvCamera, centre: np.ndarray, z: float) -> None:
        """Point the camera for a frame whose team centre is ``centre`` (x, y) at height z."""
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        if self.kind == "top":
            cam.lookat[:] = [self.top_centre[0], self.top_centre[1], self.z]
            cam.distance, cam.azimuth, cam.elevation = self.top_distance, 90.0, -90.0
            return
        gap = self.goal - centre
        far = float(np.hypot(*gap))
        if far > 3.0 or self._azimuth is None:  # near the targets the direction is noise
            want = math.degrees(math.atan2(gap[1], gap[0])) if far > 1e-9 else 45.0
            if self._azimuth is None:
                self._azimuth = want
            else:  # turn a quarter of the way each frame, the short way round
                self._azimuth += 0.25 * (math.remainder(want - self._azimuth, 360.0))
        ahead = min(0.3 * far, 20.0)
        unit = gap / far if far > 1e-9 else np.zeros(2)
        cam.lookat[:] = [centre[0] + ahead * unit[0], centre[1] + ahead * unit[1], z]
        cam.distance = float(np.clip(0.55 * far + 12.0, 14.0, 70.0))
        cam.azimuth, cam.elevation = self._azimuth, -30.0

    def metres_per_pixel(self, height_px: int) -> float | None:
        """Ground scale of the top view (None for the perspective chase view)."""
        if self.kind != "top":
            return None
        return 2.0 * self.top_distance * math.tan(self.fovy / 2) / height_px


def _font(size: int):
    from matplotlib import font_manager
    from PIL import ImageFont

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def _nice_length(metres: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``metres``."""
    power = 10.0 ** math.floor(math.log10(metres))
    return max(f * power for f in (1.0, 2.0, 5.0) if f * power <= metres)


class Overlay:
    """Text and marks drawn on each frame: the scenario and simulated time, the distance
    left to the targets, a legend of the robots' colours and the targets, and (top view) a
    scale bar."""

    def __init__(self, world: World, width: int, height: int, colours: list[np.ndarray],
                 metres_per_px: float | None) -> None:
        self.name = world.scenario.name
        self.goal = world.scenario.team.target.mean(axis=0)
        self.size = max(11, height // 28)
        self.font, self.small = _font(self.size), _font(max(9, self.size * 4 // 5))
        self.colours = [tuple(int(255 * v) for v in c[:3]) for c in colours]
        self.width, self.height = width, height
        self.scale = None
        if metres_per_px is not None:
            metres = _nice_length(0.2 * width * metres_per_px)
            self.scale = (metres, metres / metres_per_px)

    def draw(self, frame: np.ndarray, t: float, centre: np.ndarray) -> np.ndarray:
        """The frame with the overlay (a new array)."""
        from PIL import Image, ImageDraw

        img = Image.fromarray(frame)
        d = ImageDraw.Draw(img, "RGBA")
        pad, line = self.size // 2, self.size + 6
        left = float(np.hypot(*(self.goal - centre)))
        top = [f"{self.name}   t = {t:6.1f} s", f"to the targets: {left:6.1f} m"]
        box_w = pad * 2 + int(max(self.font.getlength(text) for text in top))
        d.rectangle([0, 0, box_w, pad + line * len(top)], fill=(0, 0, 0, 110))
        for k, text in enumerate(top):
            d.text((pad, pad // 2 + k * line), text, font=self.font, fill=(255, 255, 255))
        y = self.height - pad - line
        x = pad
        for i, rgb in enumerate(self.colours):  # legend, bottom left
            d.rectangle([x, y + 3, x + self.size, y + 3 + self.size], fill=rgb)
            d.text((x + self.size + 4, y), f"robot {i + 1}", font=self.small,
                   fill=(255, 255, 255), stroke_width=2, stroke_fill=(0, 0, 0))
            x += self.size + 8 + int(self.small.getlength(f"robot {i + 1}")) + 10
        d.rectangle([x, y + 3, x + self.size, y + 3 + self.size], fill=(25, 230, 50))
        d.text((x + self.size + 4, y), "targets", font=self.small, fill=(255, 255, 255),
               stroke_width=2, stroke_fill=(0, 0, 0))
        if self.scale is not None:  # scale bar, bottom right
            metres, px = self.scale
            x1 = self.width - pad
            x0 = x1 - int(round(px))
            yb = self.height - pad - 4
            d.rectangle([x0, yb - 4, x1, yb], fill=(255, 255, 255), outline=(0, 0, 0))
            label = f"{metres:g} m"
            d.text((x1 - self.small.getlength(label), yb - 8 - self.size), label,
                   font=self.small, fill=(255, 255, 255), stroke_width=2, stroke_fill=(0, 0, 0))
        return np.asarray(img)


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


def simulate_history(world: World, controller: Controller, physics: str,
                     fault: Fault | None = None, fault_seed: int = 0) -> dict[str, np.ndarray]:
    """Run the episode (with an injected fault, if any) and keep what rendering needs."""
    r = run_episode(world, controller, physics, fault=fault, fault_seed=fault_seed)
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
    t = hist["t"]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    trail_stride = max(1, int(round(_TRAIL_EVERY_S / dt)))
    colours = [np.array(_rgb(ROBOT_COLOURS[i % len(ROBOT_COLOURS)]))
               for i in range(world.n_robots)]
    view = CameraPath(camera, model, hist, world.goal_positions(), width / height)
    overlay = Overlay(world, width, height, colours, view.metres_per_pixel(height))
    cam = mujoco.MjvCamera()
    mpp = view.metres_per_pixel(height)
    trail_width = _TRAIL_WIDTH_M[camera] if mpp is None else max(_TRAIL_WIDTH_M[camera], 3 * mpp)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except mujoco.FatalError as exc:
        raise TestbedError(f"cannot render {width} x {height} px here ({exc})") from None
    with renderer:
        for k in frame_samples(t, fps, speed, max_seconds):
            set_box_pose(model, data, hist["box_pos"][k], hist["box_quat"][k])
            mujoco.mj_forward(model, data)
            centre = hist["robot_pos"][k, :, :2].mean(axis=0)
            view.update(cam, centre, float(hist["robot_pos"][k, :, 2].mean()))
            renderer.update_scene(data, camera=cam)
            stride_k = max(trail_stride, -(-k // _TRAIL_MAX_POINTS))  # software GL: few geoms
            past = hist["robot_pos"][:k + 1:stride_k].copy()
            past = np.concatenate([past, hist["robot_pos"][k:k + 1]], axis=0)
            past[..., 2] += _TRAIL_LIFT_M
            for i in range(world.n_robots):
                _add_trail(renderer.scene, past[:, i], colours[i], trail_width)
            yield overlay.draw(renderer.render(), float(t[k] - t[0]), centre)


def check_video_settings(fps: int, speed: float, max_seconds: float | None, width: int,
                         height: int) -> None:
    """Refuse settings no video can have (TestbedError), before any episode is run."""
    if not (0 < fps <= MAX_FPS and math.isfinite(speed) and speed > 0):
        raise TestbedError(f"--fps must be 1 to {MAX_FPS} and --speed finite and positive")
    if not (16 <= width <= MAX_PIXELS and 16 <= height <= MAX_PIXELS) or width % 2 or height % 2:
        raise TestbedError(f"the video size must be even, 16 to {MAX_PIXELS} px a side (H.264), "
                           f"got {width} x {height}")
    if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds > 0):
        raise TestbedError(f"--max-seconds must be finite and positive, got {max_seconds}")


def render_video(world: World, hist: dict[str, np.ndarray], out: Path, camera: str = "chase",
                 fps: int = 20, speed: float = 4.0, max_seconds: float | None = None,
                 width: int = 960, height: int = 544) -> int:
    """Render a history of a world to an mp4 (h264 via imageio-ffmpeg), with a progress bar.

    Returns:
        The number of frames written.
    """
    import imageio.v2 as imageio
    from tqdm import tqdm

    check_video_settings(fps, speed, max_seconds, width, height)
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
