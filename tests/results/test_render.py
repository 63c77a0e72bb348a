"""Headless rendering: a few frames through `python -m testbed.render`, checked as images."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from testbed.errors import RenderError
from testbed.results.gl import configure_gl

from _support import save_history


def _run_render(args: list[str], env_gl: str | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY",
                                                            "PYOPENGL_PLATFORM")}
    if env_gl:
        env["MUJOCO_GL"] = env_gl
    return subprocess.run([sys.executable, "-m", "testbed.render", *args], env=env,
                          capture_output=True, text=True, timeout=600)


def _frames(path: Path) -> np.ndarray:
    import imageio.v2 as imageio

    with imageio.get_reader(path, format="FFMPEG") as reader:
        return np.stack([frame for frame in reader])  # noqa: C416 - len(reader) is inf


@pytest.mark.parametrize("camera", ["chase", "top"])
def test_render_frames_headless(write_scenario, flat_doc, tmp_path, camera) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [15.0, 8.0], "radius": 2.0, "height_m": 2.0}]
    path = write_scenario(flat_doc)
    out = tmp_path / f"{camera}.mp4"
    proc = _run_render(["--scenario", str(path), "--controller", "apf", "--camera", camera,
                        "--max-seconds", "6", "--fps", "5", "--speed", "2", "--width", "320",
                        "--height", "240", "--out", str(out)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    frames = _frames(out)
    assert frames.shape == (16, 240, 320, 3)  # 6 s at 2 s per video second, 5 fps: 16 frames
    assert frames.std(axis=(1, 2, 3)).min() > 10  # not blank
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.5  # it moves
    diffs = [np.abs(frames[k + 1].astype(int) - frames[k].astype(int)).mean()
             for k in range(len(frames) - 1)]
    assert sum(d > 0 for d in diffs) >= len(diffs) // 2
    scene = frames[0][48:-48].max(axis=-1)  # between the overlay's text at top and bottom
    assert (scene < 12).mean() < 0.005  # sky and a plain beyond the map's edge, no black void
    corner = frames[0][:30, :120].max(axis=-1)
    assert (corner > 230).mean() > 0.02  # the white text of the time overlay


def test_render_replays_history(write_scenario, flat_doc, tmp_path) -> None:
    from testbed import evaluate as evaluate_cli

    path = write_scenario(flat_doc)
    assert evaluate_cli.main(["--scenario", str(path), "--controller", "apf", "--no-figures",
                              "--out", str(tmp_path / "ev")]) == 0
    out = tmp_path / "replay.mp4"
    proc = _run_render(["--scenario", str(path), "--history", str(tmp_path / "ev" /
                        "history.npz"), "--camera", "top", "--fps", "4", "--speed", "10",
                        "--width", "160", "--height", "128", "--out", str(out)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    hist = np.load(tmp_path / "ev" / "history.npz")
    expected = len(range(0, len(hist["t"]), int(round(10 / 4 / 0.1))))
    assert _frames(out).shape[0] == expected


def test_render_bad_history(write_scenario, flat_doc, tmp_path) -> None:
    path = write_scenario(flat_doc)
    (tmp_path / "h.npz").write_bytes(b"junk")
    proc = _run_render(["--scenario", str(path), "--history", str(tmp_path / "h.npz"),
                        "--out", str(tmp_path / "x.mp4")])
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "history" in proc.stderr


def test_missing_gl_library_names_packages(monkeypatch) -> None:
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("ctypes.util.find_library", lambda name: None)
    with pytest.raises(RenderError, match="libegl1.*libosmesa6"):
        configure_gl()


def test_gl_choice_respects_env(monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert configure_gl() == "osmesa"


def _world(write_scenario, flat_doc):
    from testbed.scenario.load import load_scenario
    from testbed.sim.world import build_world

    return build_world(load_scenario(write_scenario(flat_doc)))


def test_history_values_are_checked_and_made_float(write_scenario, flat_doc, tmp_path) -> None:
    from testbed.errors import HistoryError
    from testbed.results.video import load_history

    world = _world(write_scenario, flat_doc)
    ints = load_history(save_history(tmp_path / "int.npz", robot_pos=np.ones((10, 4, 3), int),
                                      box_quat=np.tile([2, 0, 0, 0], (10, 1))), world)
    assert ints["robot_pos"].dtype == np.float64 and (ints["robot_pos"] == 1.0).all()
    assert (ints["box_quat"] == [1.0, 0, 0, 0]).all()  # normalised
    np.save(tmp_path / "plain.npy", np.zeros((10, 4, 3)))
    (tmp_path / "text.npz").write_text("t,x\n0,1\n")
    bad = {
        "plain.npy": "not a .npz archive",
        "text.npz": "not a .npz archive",
        "complex.npz": "real numbers",
        "zero_quat.npz": "zero quaternion",
        "far.npz": "positions beyond",
        "timedelta.npz": "real numbers",
    }
    save_history(tmp_path / "complex.npz", robot_pos=np.zeros((10, 4, 3), complex))
    save_history(tmp_path / "zero_quat.npz", box_quat=np.zeros((10, 4)))
    save_history(tmp_path / "far.npz", box_pos=np.full((10, 3), 1e300))
    save_history(tmp_path / "timedelta.npz", t=np.arange(10).astype("m8[s]"))
    for name, fragment in bad.items():
        with pytest.raises(HistoryError, match=fragment):
            load_history(tmp_path / name, world)


def test_frames_sample_simulated_time_at_speed_over_fps() -> None:
    from testbed.errors import TestbedError
    from testbed.results.video import frame_samples

    t = np.arange(11) * 0.1  # 1 s of history
    # 1 simulated second per video second at 20 fps: each 0.1 s sample shows for two frames
    assert frame_samples(t, 20, 1.0, None).tolist() == [k // 2 for k in range(21)]
    assert frame_samples(t, 20, 4.0, None).tolist() == [0, 2, 4, 6, 8, 10]
    assert frame_samples(t, 20, 4.0, 0.5).tolist() == [0, 2, 4]
    assert frame_samples(t, 5, 100.0, None).tolist() == [0]
    with pytest.raises(TestbedError, match="frames"):
        frame_samples(np.arange(2) * 1e6, 240, 1e-3, None)


@pytest.mark.parametrize(("width", "height", "fps"), [(63, 48, 20), (64, 47, 20), (64, 48, 241)])
def test_odd_video_sizes_and_huge_rates_are_refused(write_scenario, flat_doc, tmp_path,
                                                    width: int, height: int, fps: int) -> None:
    from testbed.errors import TestbedError
    from testbed.results.video import check_video_settings

    with pytest.raises(TestbedError, match="even|--fps"):
        check_video_settings(fps, 4.0, None, width, height)


def _in_view(cam, point: np.ndarray, fovy_deg: float, aspect: float) -> bool:
    """Whether a point is inside the picture of a MuJoCo free camera (its own projection)."""
    az, el = np.radians(cam.azimuth), np.radians(cam.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    eye = np.asarray(cam.lookat) - cam.distance * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    v = point - eye
    depth = v @ forward
    t = np.tan(np.radians(fovy_deg) / 2)
    return bool(depth > 0 and abs(v @ right) <= depth * t * aspect and abs(v @ up) <= depth * t)


def test_the_chase_camera_keeps_the_team_and_its_targets_in_view() -> None:
    """A history that drives 80 m and turns: in every frame the team's centre and every
    target are inside the picture."""
    import mujoco

    from testbed.results.video import CameraPath

    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    s = np.linspace(0.0, 1.0, 400)
    centre = np.stack([10 + 70 * s, 10 + 40 * np.sin(2 * s)], axis=1)
    pos = np.zeros((s.size, 4, 3))
    pos[..., :2] = centre[:, None, :] + [[-1, 1], [1, 1], [1, -1], [-1, -1]]
    goals = np.array([[79.0, 41.0], [81.0, 41.0], [81.0, 39.0], [79.0, 39.0]])
    hist = {"robot_pos": pos}
    for kind in ("chase", "top"):
        view = CameraPath(kind, model, hist, goals, 16 / 9)
        cam = mujoco.MjvCamera()
        for k in range(s.size):
            view.update(cam, centre[k], 0.0)
            for p in (np.append(centre[k], 0.0), *np.c_[goals, np.zeros(4)]):
                assert _in_view(cam, p, model.vis.global_.fovy, 16 / 9), (kind, k, p)


def test_scale_bar_lengths() -> None:
    from testbed.results.video import _nice_length

    assert [_nice_length(x) for x in (0.7, 1.0, 3.3, 7.0, 19.0, 240.0)] == [
        0.5, 1.0, 2.0, 5.0, 10.0, 200.0]


def test_render_several_scenarios_into_a_directory(write_scenario, flat_doc, tmp_path) -> None:
    a = write_scenario({**flat_doc, "name": "one"})
    b = write_scenario({**flat_doc, "name": "two"})
    out = tmp_path / "videos"
    proc = _run_render(["--scenario", str(a), str(b), "--controller", "apf", "--max-time-s",
                        "2", "--fps", "5", "--width", "160", "--height", "128", "--out",
                        str(out)])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["one.mp4", "two.mp4"]
    assert _frames(out / "two.mp4").shape[1:] == (128, 160, 3)
    bad = _run_render(["--scenario", str(a), str(b), "--history", str(tmp_path / "h.npz"),
                       "--out", str(out)])
    assert bad.returncode == 2 and "--history replays one episode" in bad.stderr
