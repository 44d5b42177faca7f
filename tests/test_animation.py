"""The Meshcat animation: cylinder poses from the pins, the HTML recording, what it shows, and
where its web server listens."""

import functools
import ipaddress
import math
import os
import shutil
import time

import numpy as np
import psutil
import pytest
from PIL import Image

from drake_crane.cli import animate
from drake_crane.cli.main import main
from drake_crane.viz import animation
from drake_crane.viz.animation import CylinderShape, cylinder_poses, screenshot
from drake_crane.viz.chromium import ChromiumError, render_png

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _ends(X, length):
    """The two end points (x, z) of a centred z-axis cylinder posed by ``X``."""
    axis = X.rotation().matrix()[:, 2]
    c = X.translation()
    return (c - 0.5 * length * axis)[[0, 2]], (c + 0.5 * length * axis)[[0, 2]], axis


@pytest.mark.parametrize("k, name", [(0, "lift"), (1, "tilt")])
def test_barrel_and_rod_sit_on_the_pins_and_the_rod_extends(geometry, config, k, name):
    cylinder = (config.hydraulics.lift, config.hydraulics.tilt)[k]
    shapes = [CylinderShape.of(c) for c in (config.hydraulics.lift, config.hydraulics.tilt)]
    shape = shapes[k]
    exposed = []
    # Two piston positions inside the stroke, mapped back to joint angles by the inverse.
    for x in (0.1, 0.45):
        q = [-1.2, -1.0]
        q[k] = geometry.cylinders[k].joint_angle(x)
        poses = cylinder_poses(geometry, shapes, q)
        pins = geometry.pins_world(*q)
        b0, b1, b_axis = _ends(poses[f"{name}_barrel"], shape.barrel_length)
        r0, r1, r_axis = _ends(poses[f"{name}_rod"], shape.rod_length)
        # The barrel starts at the barrel pin, the rod ends at the rod pin, on one axis.
        near_b = b0 if np.linalg.norm(b0 - pins[f"{name}_barrel"]) < 1e-9 else b1
        near_r = r0 if np.linalg.norm(r0 - pins[f"{name}_rod"]) < 1e-9 else r1
        assert np.allclose(near_b, pins[f"{name}_barrel"], atol=1e-9)
        assert np.allclose(near_r, pins[f"{name}_rod"], atol=1e-9)
        assert abs(abs(b_axis @ r_axis) - 1.0) < 1e-12 and abs(b_axis[1]) < 1e-12
        # Pin to pin the cylinder is dead_length + x long (law of cosines, independent).
        assert math.dist(near_b, near_r) == pytest.approx(cylinder.dead_length + x, abs=1e-9)
        exposed.append(math.dist(near_b, near_r) - shape.barrel_length)
    # The rod shows out of the barrel by as much as the piston moved, and never leaves it.
    assert exposed[1] - exposed[0] == pytest.approx(0.35, abs=1e-9)
    assert shape.barrel_length + shape.rod_length > cylinder.dead_length + cylinder.stroke
    assert shape.rod_length < cylinder.dead_length


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short realistic SMIMO run recorded through the CLI, in the 2D side view."""
    out = tmp_path_factory.mktemp("animation") / "run.html"
    assert main(["animate", "--valve", "smimo", "--tf", "5", "--stop-time", "0.3", "--2d",
                 "--json", "--out", str(out)]) == 0  # fmt: skip
    return out


def test_html_is_self_contained_and_holds_the_recording(recording):
    html = recording.read_text()
    # Meshcat's JavaScript is inlined: the page loads no script from anywhere.
    assert "<script src=" not in html and "http://localhost" not in html
    assert len(html) > 500_000
    assert "set_animation" in html


def test_bad_output_exits_2(tmp_path, capsys):
    assert main(["animate", "--tf", "5", "--out", str(tmp_path / "run.mp4")]) == 2
    assert "--out" in capsys.readouterr().err


def colour_fractions(png):
    """Fractions of crane red, cylinder grey and path green pixels, and the colour count."""
    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    red = (r > 120) & (g < 70) & (b < 70)
    grey = (abs(r - g) < 12) & (abs(g - b) < 16) & (r > 60) & (r < 215)
    green = (g > 90) & (g > r + 40) & (g > b + 40)
    distinct = len(np.unique(a.reshape(-1, 3), axis=0))
    return red.mean(), grey.mean(), green.mean(), distinct


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_headless_chromium_renders_the_crane(recording, tmp_path):
    png = screenshot(recording, tmp_path / "frame.png", size=(960, 540))
    red, grey, green, distinct = colour_fractions(png)
    # A blank page, or a scene without the crane, is one or two colours with no red.
    assert distinct > 200
    assert red > 0.015  # the booms and pillar (URDF visuals): 3.3 % here
    assert grey > 0.002  # the barrels and rods: 0.6 %
    assert green > 0.0003  # the reference path and the desired-point marker: 0.17 %


def test_colour_fractions_of_a_blank_frame(tmp_path):
    """The screenshot check fails on an empty white frame."""
    Image.new("RGB", (64, 48), "white").save(tmp_path / "blank.png")
    red, grey, green, distinct = colour_fractions(tmp_path / "blank.png")
    assert (red, grey, green, distinct) == (0.0, 0.0, 0.0, 1)


def listening(port):
    """The local addresses that listen on TCP ``port``."""
    return [
        ipaddress.ip_address(c.laddr.ip)
        for c in psutil.net_connections(kind="tcp")
        if c.status == psutil.CONN_LISTEN and c.laddr.port == port
    ]


def test_animate_listens_on_loopback_only_unless_asked(tmp_path, monkeypatch):
    """Drake's default host is every interface; ``animate`` binds Meshcat to localhost, and
    ``--meshcat-host '*'`` opens it."""
    servers = []

    def server(*args, **kwargs):
        servers.append(real(*args, **kwargs))
        return servers[-1]

    real = animation.meshcat_server
    monkeypatch.setattr(animation, "meshcat_server", server)
    argv = ["animate", "--tf", "5", "--stop-time", "0.02", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a.html")]) == 0
    addresses = listening(servers[0].port())
    assert addresses and all(a.is_loopback for a in addresses)
    assert main([*argv, "--out", str(tmp_path / "b.html"), "--meshcat-host", "*"]) == 0
    assert any(a.is_unspecified for a in listening(servers[1].port()))
    assert (tmp_path / "a.html").stat().st_size > 500_000


@pytest.fixture
def fake_chromium(tmp_path, monkeypatch):
    """Put a shell script named ``chromium`` first on ``PATH``; it logs its pid and profile,
    then runs ``body``."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    log = tmp_path / "calls.txt"

    def install(body):
        script = bin_dir / "chromium"
        profile = 'for a in "$@"; do case "$a" in --user-data-dir=*) p="$a";; esac; done'
        script.write_text(f'#!/bin/sh\n{profile}\necho "$$ $p" >> {log}\n{body}\n')
        script.chmod(0o755)
        monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
        return log

    return install


def group_ends(pgid, within_s=5.0):
    """Whether process group ``pgid`` is gone within ``within_s`` (killed members are reaped
    by init a moment after their parent)."""
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_a_hung_browser_is_killed_on_each_try_and_named(tmp_path, fake_chromium):
    """A browser that never answers: each try is killed (its whole process group) at the
    deadline with a fresh profile, and the error names the step it stuck in."""
    log = fake_chromium("sleep 30 & wait")
    start = time.monotonic()
    with pytest.raises(ChromiumError, match=r"timed out after 0.5 s while opening a tab \(2 tries"):
        screenshot(tmp_path / "x.html", tmp_path / "x.png", timeout_s=0.5)
    assert time.monotonic() - start < 10
    calls = [line.split() for line in log.read_text().splitlines()]
    assert len(calls) == 2 and calls[0][1] != calls[1][1]  # a fresh profile for each try
    assert all(group_ends(int(pid)) for pid, _ in calls)  # the shell and its sleeping child
    assert not (tmp_path / "x.png").exists()


def test_a_browser_that_exits_is_named(tmp_path, fake_chromium):
    fake_chromium("exit 1")
    with pytest.raises(ChromiumError, match="Chromium exited while opening a tab"):
        screenshot(tmp_path / "x.html", tmp_path / "x.png", timeout_s=5, tries=1)


def test_no_chromium_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ChromiumError, match="apt-get install chromium"):
        screenshot(tmp_path / "x.html", tmp_path / "x.png")


def test_a_hung_browser_keeps_the_page_and_says_so(tmp_path, fake_chromium, monkeypatch, capsys):
    """``animate --png`` with a browser that hangs keeps its HTML page, saves no frame and says
    why on one line."""
    fake_chromium("sleep 30 & wait")
    monkeypatch.setattr(animate, "screenshot", functools.partial(screenshot, timeout_s=0.5))
    out, png = tmp_path / "run.html", tmp_path / "frame.png"
    argv = ["animate", "--tf", "5", "--stop-time", "0.02", "--quiet", "--out", str(out)]
    assert main([*argv, "--png", str(png)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-crane: no frame saved: Chromium timed out")
    assert out.stat().st_size > 500_000 and not png.exists()


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_a_page_that_never_gets_ready_is_named(tmp_path):
    page = tmp_path / "blank.html"
    page.write_text("<html><body>no viewer here</body></html>")
    with pytest.raises(ChromiumError, match="while waiting until the page is ready"):
        render_png(page, tmp_path / "x.png", ready="window.never === true", timeout_s=3, tries=1)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_the_frame_is_the_one_asked_for(recording, tmp_path):
    """Playback is paused and sought: the same time gives the same pixels on every try, and
    the first frame differs from the last (the crane moved)."""

    def pixels(at_s, name):
        png = screenshot(recording, tmp_path / name, size=(480, 270), at_s=at_s)
        return np.asarray(Image.open(png).convert("RGB"))

    first = pixels(0.0, "a.png")
    assert np.array_equal(first, pixels(0.0, "b.png"))
    assert not np.array_equal(first, pixels(None, "last.png"))


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_animate_saves_the_frame_at_the_time_asked(tmp_path):
    out, png = tmp_path / "run.html", tmp_path / "frame.png"
    argv = ["animate", "--tf", "5", "--stop-time", "0.3", "--quiet", "--out", str(out)]
    assert main([*argv, "--png", str(png), "--png-at", "0.1"]) == 0
    again = screenshot(out, tmp_path / "again.png", at_s=0.1)
    last = screenshot(out, tmp_path / "last.png")
    pixels = [np.asarray(Image.open(p).convert("RGB")) for p in (png, again, last)]
    assert np.array_equal(pixels[0], pixels[1]) and not np.array_equal(pixels[0], pixels[2])


def test_the_telescope_runs_out_in_the_animation():
    """On the 3-DOF crane the telescope's rod pin moves out along its axis by the joint's
    run-out, and the drawn rod with it, while its barrel stays on the tilt boom."""
    from drake_crane.config import CraneConfig
    from drake_crane.model.geometry import crane_geometry
    from drake_crane.model.plant import make_plant

    config = CraneConfig()
    config.crane.urdf = "hiab_xs031_3dof.urdf"
    g = crane_geometry(make_plant(urdf=config.crane.urdf)[0], config)
    shapes = [CylinderShape.of(c) for _, c in config.cylinders()]
    q_in, q_out = (-1.3, -1.9, 0.1), (-1.3, -1.9, 0.9)
    poses = [cylinder_poses(g, shapes, q) for q in (q_in, q_out)]
    pins = [g.pins_world(*q) for q in (q_in, q_out)]
    moved = np.subtract(pins[1]["extension_rod"], pins[0]["extension_rod"])
    assert np.linalg.norm(moved) == pytest.approx(0.8, rel=1e-9)
    assert np.allclose(pins[0]["extension_barrel"], pins[1]["extension_barrel"])
    rod = [p["extension_rod"].translation()[[0, 2]] for p in poses]
    assert np.allclose(rod[1] - rod[0], moved, atol=1e-9)
