"""``drake-crane animate``: a run recorded as a self-contained Meshcat animation.

Meshcat draws the crane from the URDF visuals (``MeshcatVisualizer``, added by
``build_diagram``). The cylinders are massless in the plant, so they have no
visuals there: ``CylinderVisuals`` draws each as a barrel and a rod, posed
every frame from the pin positions (``CraneGeometry.pins_world``), so the rod
visibly slides out of the barrel as the piston moves. The reference rectangle
is drawn as a line, with a marker at the desired tool point. The recording is
saved with ``Meshcat.StaticHtml()``: one HTML file that plays offline.

Meshcat is a web server. Drake's default host is ``*`` (every network
interface, unauthenticated); ``meshcat_server`` binds it to ``localhost``
unless another host is asked for explicitly.
"""

import dataclasses as dc
import ipaddress
import math
import socket

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_crane.config import ConfigError, CraneConfig
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.geometry import CraneGeometry
from drake_crane.viz.chromium import render_png

PATH_SAMPLES = 200  # poses along the path for its drawn line and the view
FPS = 64.0  # MeshcatVisualizer's default publish rate: one recorded frame per publish
MESHCAT_HOST = "localhost"  # only this machine can connect; "*" opens every interface
ROOT = "/crane_overlay"
# The cylinders lie in the crane's plane; drawn this far towards the viewer (-y)
# they stay visible in front of the booms in the side view.
CYLINDER_Y = -0.15
# Meshcat's control panel (a dat.GUI) is hidden in a saved frame.
HIDE_CONTROLS = "viewer.gui.domElement.style.display = 'none'"
PATH_Y = -0.25
BARREL_RGBA = Rgba(0.55, 0.57, 0.60, 1.0)
ROD_RGBA = Rgba(0.85, 0.87, 0.90, 1.0)
PATH_RGBA = Rgba(0.05, 0.45, 0.10, 1.0)
MARKER_RGBA = Rgba(0.10, 0.75, 0.20, 1.0)


@dc.dataclass(frozen=True)
class CylinderShape:
    """Visual sizes of one cylinder: the barrel from its pin, the rod from its pin."""

    barrel_length: float
    barrel_radius: float
    rod_length: float
    rod_radius: float

    @classmethod
    def of(cls, cylinder):
        """Sizes from the cylinder's data.

        At ``x = 0`` the pins are ``dead_length`` apart and at ``x = stroke``
        ``dead_length + stroke``: a barrel ``0.9 dead_length`` long and a rod
        ``stroke + 0.2 dead_length`` long overlap by at least ``0.1 dead_length``.
        """
        return cls(
            barrel_length=0.9 * cylinder.dead_length,
            barrel_radius=0.7 * cylinder.bore_diameter,
            rod_length=cylinder.stroke + 0.2 * cylinder.dead_length,
            rod_radius=0.5 * cylinder.rod_diameter,
        )


def _along(start, unit, length, y):
    """The pose of a ``Cylinder`` (axis z, centred) from ``start`` along ``unit`` in x-z."""
    centre = (start[0] + 0.5 * length * unit[0], y, start[1] + 0.5 * length * unit[1])
    # A rotation by theta about y turns z into (sin theta, 0, cos theta).
    return RigidTransform(RotationMatrix.MakeYRotation(math.atan2(unit[0], unit[1])), centre)


def cylinder_poses(geometry: CraneGeometry, shapes, q, y=CYLINDER_Y):
    """World poses of every cylinder's ``<name>_barrel`` and ``<name>_rod`` at the joint
    positions ``q``."""
    pins = geometry.pins_world(*q)
    poses = {}
    for name, shape in zip(geometry.names, shapes):
        b, r = pins[f"{name}_barrel"], pins[f"{name}_rod"]
        ell = math.hypot(r[0] - b[0], r[1] - b[1])
        u = ((r[0] - b[0]) / ell, (r[1] - b[1]) / ell)
        poses[f"{name}_barrel"] = _along(b, u, shape.barrel_length, y)
        poses[f"{name}_rod"] = _along(r, (-u[0], -u[1]), shape.rod_length, y)
    return poses


class CylinderVisuals(LeafSystem):
    """Poses the cylinders' barrels and rods and the reference marker in Meshcat.

    Inputs: ``plant_state`` [q (n), v (n)] and ``desired_tool`` [x, z, xdot, zdot].
    Publishes at ``fps``; while Meshcat records, every pose goes into the recording
    at the context's time.
    """

    def __init__(self, meshcat: Meshcat, geometry: CraneGeometry, config: CraneConfig, fps=FPS):
        super().__init__()
        self.set_name("cylinder_visuals")
        self.meshcat, self.geometry = meshcat, geometry
        cylinders = config.cylinders()
        self.shapes = [CylinderShape.of(c) for _, c in cylinders]
        self.n = len(cylinders)
        self._state = self.DeclareVectorInputPort("plant_state", 2 * self.n)
        self._tool = self.DeclareVectorInputPort("desired_tool", 4)
        for name, shape in zip(geometry.names, self.shapes):
            meshcat.SetObject(
                f"{ROOT}/{name}_barrel",
                Cylinder(shape.barrel_radius, shape.barrel_length),
                BARREL_RGBA,
            )
            meshcat.SetObject(
                f"{ROOT}/{name}_rod", Cylinder(shape.rod_radius, shape.rod_length), ROD_RGBA
            )
        meshcat.SetObject(f"{ROOT}/reference_point", Sphere(0.05), MARKER_RGBA)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclarePeriodicPublishEvent(1.0 / fps, 0.0, self._publish)

    def _publish(self, context):
        t = context.get_time()
        q = self._state.Eval(context)
        for path, X in cylinder_poses(self.geometry, self.shapes, q[: self.n]).items():
            self.meshcat.SetTransform(f"{ROOT}/{path}", X, t)
        p = self._tool.Eval(context)
        self.meshcat.SetTransform(
            f"{ROOT}/reference_point", RigidTransform([p[0], PATH_Y, p[1]]), t
        )


def path_poses(path, samples=PATH_SAMPLES):
    """The joint positions along the whole path, at ``samples`` times."""
    return [tuple(path.joints(t)[0]) for t in np.linspace(0.0, path.duration, samples)]


def draw_reference_path(meshcat: Meshcat, geometry: CraneGeometry, poses):
    """The tool point's reference path through ``poses``, as a line in front of the crane."""
    pts = [geometry.tool_position(*q) for q in poses]
    vertices = np.array([[p[0] for p in pts], [PATH_Y] * len(pts), [p[1] for p in pts]])
    meshcat.SetLine(f"{ROOT}/reference_path", vertices, 3.0, PATH_RGBA)


def frame_bounds(geometry: CraneGeometry, poses, margin=0.8):
    """A side-view window (xmin, xmax, zmin, zmax) that holds the pillar, booms and path.

    The booms' extremes are taken along the path, from the cylinder pins and the tool point.
    """
    points = [(0.0, -0.5), geometry.joints[0].pivot]
    for q in poses:
        points += [geometry.tool_position(*q), *geometry.pins_world(*q).values()]
    xs, zs = [p[0] for p in points], [p[1] for p in points]
    return min(xs) - margin, max(xs) + margin, min(zs) - margin, max(zs) + margin


def set_view(meshcat: Meshcat, geometry: CraneGeometry, poses, render_2d=False):
    """Look at the crane from its side (-y): orthographic in 2D, else in perspective."""
    xmin, xmax, zmin, zmax = frame_bounds(geometry, poses)
    cx, cz = 0.5 * (xmin + xmax), 0.5 * (zmin + zmax)
    if render_2d:
        # The camera looks down its +y at the window's centre; the window is
        # relative to the camera. Meshcat keeps its left edge and height and sets
        # the width from the page's aspect ratio: a 16:9 window stays centred.
        half_w = 0.5 * max(xmax - xmin, 16 / 9 * (zmax - zmin))
        meshcat.Set2dRenderMode(
            RigidTransform([cx, -10.0, cz]), -half_w, half_w, zmin - cz, zmax - cz
        )
        meshcat.SetCameraPose([cx, -10.0, cz], [cx, 0.0, cz])
    else:
        meshcat.ResetRenderMode()
        # Far enough that Meshcat's 75-degree field of view holds the window's height.
        distance = 0.65 * (zmax - zmin) / math.tan(math.radians(37.5))
        meshcat.SetCameraPose([cx - 0.8, -distance, cz + 0.6], [cx, 0.0, cz])


@dc.dataclass
class Animation:
    """A recorded run: its results and handles, the Meshcat that holds it, the static HTML."""

    results: object
    handles: object
    meshcat: Meshcat
    html: str


def check_host(host: str) -> str:
    """``host`` if Meshcat can listen on it: ``localhost``, ``*`` or an address of this machine.

    An address is tried with a socket first (instantly), because Meshcat
    retries a hundred ports, resolving the name each time, before it gives up.
    """
    if host in ("localhost", "*"):
        return host
    allowed = "localhost, * (every interface) or an IP address of this machine"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise ConfigError(f"--meshcat-host {host!r}: must be {allowed}") from None
    family = socket.AF_INET6 if address.version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, 0))
        except OSError as e:
            raise ConfigError(f"--meshcat-host {host}: must be {allowed} ({e.strerror})") from None
    return host


def meshcat_server(host=MESHCAT_HOST, port=None) -> Meshcat:
    """A Meshcat server listening on ``host`` (default: loopback only) and ``port`` (or the
    first free one from 7000)."""
    check_host(host)
    try:
        return Meshcat(MeshcatParams(host=host, port=port))
    except RuntimeError as e:
        raise ConfigError(f"--meshcat-host {host}: cannot listen there ({e})") from None


def record(
    config: CraneConfig,
    meshcat=None,
    render_2d=False,
    live=False,
    progress=None,
    host=MESHCAT_HOST,
):
    """Simulate ``config`` while Meshcat records it; return the ``Animation``.

    Without ``meshcat`` a server is started on ``host``. ``live`` also sends
    every frame to connected browsers while simulating.
    """
    meshcat = meshcat or meshcat_server(host)
    meshcat.Delete()
    meshcat.DeleteRecording()

    def extend(builder, handles):
        v = builder.AddSystem(CylinderVisuals(meshcat, handles.geometry, config))
        builder.Connect(handles.station.GetOutputPort("joint_state"), v.GetInputPort("plant_state"))
        builder.Connect(
            handles.trajectory.GetOutputPort("desired_tool"), v.GetInputPort("desired_tool")
        )

    handles = build_diagram(config, meshcat=meshcat, extend=extend)
    poses = path_poses(handles.path)
    draw_reference_path(meshcat, handles.geometry, poses)
    set_view(meshcat, handles.geometry, poses, render_2d)
    meshcat.StartRecording(FPS, live)
    try:
        results = simulate(config, handles, progress=progress)
    finally:
        meshcat.StopRecording()
    meshcat.get_mutable_recording().set_clamp_when_finished(True)
    meshcat.PublishRecording()
    return Animation(results, handles, meshcat, meshcat.StaticHtml())


def screenshot(html_path, png_path, size=(1280, 720), at_s=None, timeout_s=60.0, tries=2):
    """Render the recording in ``html_path`` at ``at_s`` seconds (default: its last frame)
    with headless Chromium (software WebGL) and save it as a PNG.

    The page is ready once Meshcat has loaded the animation, which Drake's static page
    sends after the scene; the camera target comes right after it, so the frame waits a
    few more animation frames. Playback is then paused and sought to ``at_s``, which makes
    the frame the same on every machine, however fast. Meshcat's control panel is hidden.
    Raises ``ChromiumError``.
    """
    seek = "viewer.animator.duration" if at_s is None else repr(float(at_s))
    frames = "new Promise(done => { let n = 0; const f = () => ++n < 8 ? "
    frames += "requestAnimationFrame(f) : done(null); requestAnimationFrame(f); })"
    return render_png(
        html_path,
        png_path,
        ready="typeof viewer !== 'undefined' && viewer.animator.duration > 0",
        prepare=f"({frames}).then(() => {{ viewer.animator.pause(); "
        f"viewer.animator.seek({seek}); {HIDE_CONTROLS}; return {frames}; }})",
        size=size,
        timeout_s=timeout_s,
        tries=tries,
    )
