"""Playback: symmetry extension, resampling, the meshcat scene, the HTML in Chromium, the server."""

from __future__ import annotations

import base64
import ipaddress
import math
import re
import shutil
import socket
import subprocess
import tempfile
import urllib.request
from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from biped_opt.model import load_robot
from biped_opt.viz import (
    VisualizationError,
    extend_by_symmetry,
    playback,
    resample,
    serve,
    stop_server,
)
from biped_opt.viz.playback import _SERVERS, build_scene, write_html

WIDTH, HEIGHT = 800, 600
HALF_PERIOD = 0.4  # [s]
STEP = 0.15  # [m]


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _pair_indices(robot) -> list[tuple[int, int]]:
    perm = robot.symmetry.permutation_q()
    pairs = []
    for i in range(3, robot.model.nq):
        j = int(np.argmax(np.abs(perm[i])))
        if i < j:
            pairs.append((i, j))
    return pairs


def scissor_gait(robot, t: np.ndarray) -> np.ndarray:
    """An analytic motion with q(t + T_h) = Pi q(t) + L e_x for all t (paired joints swap)."""
    q = np.tile(robot.q_reference(), (t.size, 1))
    q[:, 0] = STEP * t / HALF_PERIOD
    q[:, 1] += 0.01 * np.cos(2.0 * np.pi * t / HALF_PERIOD)
    for k, (i, j) in enumerate(_pair_indices(robot)):
        swing = (0.3 / (k + 1)) * np.sin(np.pi * t / HALF_PERIOD - 0.5 * np.pi + 0.3 * k)
        q[:, i] += swing
        q[:, j] -= swing
    return q


# ---------------------------------------------------------------------------------- trajectory


def test_extend_by_symmetry_matches_the_analytic_periodic_motion(robot):
    t = np.linspace(0.0, HALF_PERIOD, 17)
    q = scissor_gait(robot, t)
    perm = robot.symmetry.permutation_q()
    assert np.allclose(q[-1], perm @ q[0] + STEP * np.eye(robot.model.nq)[0])  # fixture check
    tt, qq = extend_by_symmetry(t, q, perm, STEP, 5)
    assert tt.shape == (5 * 16 + 1,) and qq.shape == (81, robot.model.nq)
    assert np.allclose(tt, np.linspace(0.0, 5 * HALF_PERIOD, 81))
    assert np.allclose(qq, scissor_gait(robot, tt), atol=1e-12)


def test_extend_by_symmetry_applies_powers_of_pi_and_the_shift():
    rng = np.random.default_rng(3)
    nq = 7
    perm = np.eye(nq)[rng.permutation(nq)] * rng.choice([-1.0, 1.0], nq)[:, None]
    t = np.sort(rng.uniform(0.0, 1.0, 9))
    q = rng.normal(size=(9, nq))
    tt, qq = extend_by_symmetry(t, q, perm, 0.7, 4, x_index=2)
    for k in range(4):
        expected = q @ np.linalg.matrix_power(perm, k).T
        expected[:, 2] += 0.7 * k
        rows = slice(0, 9) if k == 0 else slice(1 + 8 * k, 9 + 8 * k)
        got = qq[rows]
        assert np.allclose(got, expected if k == 0 else expected[1:])
        assert np.allclose(tt[rows], (t if k == 0 else t[1:]) + k * (t[-1] - t[0]))


def test_extend_by_symmetry_rejects_bad_input():
    t = np.linspace(0, 1, 5)
    q = np.zeros((5, 3))
    with pytest.raises(VisualizationError, match="permutation_q must have shape"):
        extend_by_symmetry(t, q, np.eye(4), 0.1, 2)
    with pytest.raises(VisualizationError, match="half_cycles"):
        extend_by_symmetry(t, q, np.eye(3), 0.1, 0)
    with pytest.raises(VisualizationError, match="strictly increasing"):
        extend_by_symmetry(t[::-1], q, np.eye(3), 0.1, 2)


def test_resample_is_exact_on_linear_motion_and_hits_both_ends(robot):
    rng = np.random.default_rng(5)
    t = np.sort(np.concatenate([[0.0, 0.53], rng.uniform(0.0, 0.53, 6)]))
    a, b = rng.normal(size=robot.model.nq), rng.normal(size=robot.model.nq)
    q = a + t[:, None] * b
    ft, fq = resample(t, q, 30.0, robot.model)
    assert np.allclose(ft[:-1], np.arange(ft.size - 1) / 30.0)
    assert ft[0] == 0.0 and math.isclose(ft[-1], 0.53)
    assert np.allclose(fq, a + ft[:, None] * b, atol=1e-12)


# ---------------------------------------------------------------------------------- the scene


def _decode_html_commands(text: str) -> list[dict]:
    block = text[text.index("var commands = [") :]
    block = block[: block.index("];")]
    return [
        umsgpack.unpackb(base64.b64decode(s)) for s in re.findall(r'"([A-Za-z0-9+/=]+)"', block)
    ]


def test_html_scene_holds_looping_autoplay_animation_of_every_geometry(robot, tmp_path):
    t = np.linspace(0.0, HALF_PERIOD, 21)
    q = scissor_gait(robot, t)
    path = write_html(robot, t, q, tmp_path / "gait.html", half_cycles=4, fps=25.0)
    text = path.read_text()
    assert "MeshCat.Viewer" in text
    cmds = _decode_html_commands(text)
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1 and cmds[-1] is anims[0]
    options = anims[0]["options"]
    assert options["play"] is True and options["repetitions"] == math.inf
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    assert len(clips) == robot.visual_model.ngeoms
    # keyframes: geometry placements by numeric Pinocchio at the symmetric, resampled motion
    frame_t = np.arange(0.0, 4 * HALF_PERIOD + 1e-9, 1.0 / 25.0)
    data, gdata = robot.model.createData(), pin.GeometryData(robot.visual_model)
    rng = np.random.default_rng(0)
    for f in rng.choice(frame_t.size, 4, replace=False):
        qf = scissor_gait(robot, np.array([frame_t[f]]))[0]
        pin.forwardKinematics(robot.model, data, qf)
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        for g, geom in enumerate(robot.visual_model.geometryObjects):
            clip = clips[f"/meshcat/biped/robot/{geom.name}"]
            assert clip["fps"] == 25.0
            track = next(tr for tr in clip["tracks"] if tr["name"] == ".position")
            key = track["keys"][f]
            assert math.isclose(key["time"], frame_t[f] * 25.0, abs_tol=1e-9)
            # linear interpolation between samples 0.02 s apart: error O(dt^2)
            assert np.allclose(key["value"], gdata.oMg[g].translation, atol=2e-3)
    cams = [c for c in cmds if c["path"] == "/Cameras/default/rotated/<object>"]
    assert cams and cams[0]["property"] == "position"


def test_scene_without_visuals_is_refused(robot):
    class Bare:
        model = robot.model
        visual_model = None
        symmetry = robot.symmetry

    t = np.linspace(0.0, HALF_PERIOD, 5)
    with pytest.raises(VisualizationError, match="no visual geometry"):
        write_html(Bare(), t, scissor_gait(robot, t), "unused.html")


# ---------------------------------------------------------------------------------- browser


def _chromium() -> str:
    exe = shutil.which("chromium") or (
        "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
    )
    if exe is None:
        pytest.fail(
            "Chromium is not installed: run scripts/install_test_system_deps.sh "
            "(installs Debian's chromium, as CI does)"
        )
    return exe


def _screenshot_cmd(exe: str, url: str, png: Path, budget_ms: int = 5000) -> list[str]:
    profile = tempfile.mkdtemp(prefix="chromium-profile-", dir=png.parent)
    return [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH},{HEIGHT}",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
        url,
    ]


def _screenshots(jobs: list[tuple[str, Path, int]]) -> list[np.ndarray]:
    from PIL import Image

    exe = _chromium()
    procs = [
        subprocess.Popen(
            _screenshot_cmd(exe, url, png, ms), stdout=subprocess.PIPE, stderr=subprocess.STDOUT
        )
        for url, png, ms in jobs
    ]
    images = []
    for p, (_, png, _) in zip(procs, jobs, strict=True):
        out, _ = p.communicate(timeout=120)
        assert p.returncode == 0 and png.is_file(), out.decode(errors="replace")[-2000:]
        images.append(np.asarray(Image.open(png).convert("RGB"), dtype=int))
    return images


def _project(camera, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates of world points (before the scene shift) in a WIDTH x HEIGHT window."""
    p = points + camera.scene_offset
    forward = camera.target - camera.position
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = p - camera.position
    depth = rel @ forward
    f = 1.0 / math.tan(math.radians(camera.fov_deg) / 2.0)
    x_ndc = f * (rel @ right) / depth / (WIDTH / HEIGHT)
    y_ndc = f * (rel @ up) / depth
    return np.column_stack([(x_ndc + 1) * WIDTH / 2, (1 - y_ndc) * HEIGHT / 2])


def _robot_screen_box(scene) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = scene.bounds_min, scene.bounds_max
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    px = _project(scene.camera, corners)
    return px.min(axis=0), px.max(axis=0)


def _difference_mask(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a - b).sum(axis=2) > 30


def test_standalone_html_shows_the_looping_robot_in_chromium(robot, tmp_path):
    t = np.linspace(0.0, HALF_PERIOD, 21)
    q = scissor_gait(robot, t)
    with_robot = write_html(robot, t, q, tmp_path / "robot.html")
    without = write_html(robot, t, q, tmp_path / "empty.html", robot_visible=False)
    scene = build_scene(meshcat.Visualizer(window=playback._RecordingWindow()), robot, t, q)
    duration = scene.frame_times[-1]  # [s], 4 half cycles
    late = int(1000 * (2.3 * duration))
    later = late + int(1000 * HALF_PERIOD / 2)
    img_robot, img_empty, img_late, img_later = _screenshots(
        [
            (with_robot.as_uri(), tmp_path / "robot.png", 3000),
            (without.as_uri(), tmp_path / "empty.png", 3000),
            (with_robot.as_uri(), tmp_path / "late.png", late),
            (with_robot.as_uri(), tmp_path / "later.png", later),
        ]
    )
    assert img_robot.shape == (HEIGHT, WIDTH, 3)
    # the same scene without the robot differs substantially, and only where the robot can be
    box_lo, box_hi = _robot_screen_box(scene)
    assert box_lo[0] > 0 and box_hi[0] < WIDTH and box_lo[1] > 0 and box_hi[1] < HEIGHT, (
        "the camera does not frame the whole motion"
    )
    for img in (img_robot, img_late, img_later):
        mask = _difference_mask(img, img_empty)
        assert mask.sum() > 0.02 * WIDTH * HEIGHT
        ys, xs = np.nonzero(mask)
        inside = (xs >= box_lo[0] - 3) & (xs <= box_hi[0] + 3)
        inside &= (ys >= box_lo[1] - 3) & (ys <= box_hi[1] + 3)
        assert inside.mean() > 0.99
    # the robot pixels carry the robot's own colours (pelvis, trunk, ...): most saturated ones
    diff = img_robot[_difference_mask(img_robot, img_empty)]
    assert (diff.max(axis=1) - diff.min(axis=1) > 60).mean() > 0.3
    # after more than two loops of the animation the robot still moves: it autoplays and loops
    moved = _difference_mask(img_late, img_later)
    assert moved.sum() > 0.005 * WIDTH * HEIGHT


# ---------------------------------------------------------------------------------- server


def _non_loopback_addresses() -> list[str]:
    found: set[str] = set()
    try:
        out = subprocess.run(["hostname", "-I"], capture_output=True, text=True, timeout=5)
        found.update(out.stdout.split())
    except (OSError, subprocess.SubprocessError):
        pass
    for family, target in ((socket.AF_INET, "192.0.2.1"), (socket.AF_INET6, "2001:db8::1")):
        try:
            with socket.socket(family, socket.SOCK_DGRAM) as s:
                s.connect((target, 9))  # UDP: no packet is sent, only a route is chosen
                found.add(s.getsockname()[0])
        except OSError:
            pass
    return sorted(a for a in found if not ipaddress.ip_address(a.split("%")[0]).is_loopback)


def _refused(address: str, port: int) -> bool:
    family = socket.AF_INET6 if ":" in address else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.settimeout(2.0)
        try:
            s.connect((address, port))
        except OSError:
            return True
    return False


def test_live_server_answers_on_loopback_only_and_shows_the_robot(robot, tmp_path):
    t = np.linspace(0.0, HALF_PERIOD, 21)
    q = scissor_gait(robot, t)
    url = serve(robot, t, q, open_browser=False)
    try:
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/static/", url)
        assert m, url
        port = int(m.group(1))
        with urllib.request.urlopen(url, timeout=10) as reply:
            assert reply.status == 200
            assert "meshcat" in reply.read().decode("utf-8", "replace").lower()
        zmq_port = int(_SERVERS[url].zmq_url.rsplit(":", 1)[1])
        assert _SERVERS[url].zmq_url.startswith("tcp://127.0.0.1:")
        addresses = _non_loopback_addresses()
        for address in addresses:
            assert _refused(address, port), f"the playback server answers on {address}:{port}"
            assert _refused(address, zmq_port), f"the ZeroMQ socket answers on {address}"
        empty = write_html(robot, t, q, tmp_path / "empty.html", robot_visible=False)
        img_live, img_empty = _screenshots(
            [(url, tmp_path / "live.png", 3000), (empty.as_uri(), tmp_path / "empty.png", 3000)]
        )
        assert _difference_mask(img_live, img_empty).sum() > 0.02 * WIDTH * HEIGHT
    finally:
        stop_server(url)
    assert url not in _SERVERS
    assert _refused("127.0.0.1", port)
    if not addresses:
        pytest.skip("no non-loopback address on this machine: the exposure sub-check was skipped")
