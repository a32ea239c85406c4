"""Off-screen PNG pictures of a run file's snapshot, through pyvista (VTK) with no display.

VTK crashes the whole process (a segmentation fault, not an exception) when no off-screen OpenGL backend can
load, so `offscreen_backend()` first renders a tiny scene in a child process, trying EGL
(`vtkEGLRenderWindow`: Mesa's llvmpipe on a CPU, or a GPU driver) and then OSMesa (`vtkOSOpenGLRenderWindow`).
The first that works is written to ``VTK_DEFAULT_OPENGL_WINDOW`` in this process before pyvista is imported;
where none works, `render_snapshot` raises `RenderBackendError` naming what to install, before any rendering.
pyvista is imported inside the functions only, so `import taisph.render` costs nothing where it is absent.

Pictures, per field (pressure in Pa, speed = |velocity| in m/s):
    perspective  (3D runs) the tank seen from the front-left and above, with the tank walls between the
                 camera and the water (the front and left walls) left out, so the water's faces show.
    front        the vertical plane, looking along +y (x to the right, z up, parallel projection); in 3D the
                 section through the middle of the tank's width (particles with y >= the section, the back
                 wall left out, so the open top shows as open).
Fluid particles are coloured by the field, every solid particle (wall, moving wall, plate) is grey; particles
are drawn as shaded splats one particle spacing dx across. A 2D run is drawn in the (x, z) plane as written by
`taisph.vtk` (x, 0, z).
"""
from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .kinds import Kind

ENV = "VTK_DEFAULT_OPENGL_WINDOW"
WINDOWS = (  # (VTK window class, name, Debian packages it needs)
    ("vtkEGLRenderWindow", "EGL", "libegl1 libgl1-mesa-dri"),
    ("vtkOSOpenGLRenderWindow", "OSMesa", "libosmesa6"),
)
FIELDS = {  # field: (scalar-bar title, colour map)
    "pressure": ("pressure (Pa)", "turbo"),
    "speed": ("speed (m/s)", "viridis"),
}
VIEWS = ("perspective", "front")
WALL_GREY = (0.62, 0.62, 0.62)
PROBE_TIMEOUT_S = 120.0

_PROBE = r"""
import pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(40, 30))
try:
    p.add_mesh(pv.Sphere(), color="red")
    img = p.screenshot(return_img=True)
    name = p.ren_win.GetClassName()
finally:
    p.close()
print("taisph-probe", name, img.shape[1], img.shape[0], int(img.std() > 0))
"""


class RenderBackendError(RuntimeError):
    """No off-screen rendering here; the message says what to install."""


class Backend(NamedTuple):
    """The answer of `offscreen_backend`: the VTK window class that renders off screen (None if none does) and
    a sentence saying why (what to install where none does)."""

    window: str | None
    reason: str


_cache: dict[str, Backend] = {}


def _probe(window: str, timeout: float) -> str | None:
    """Render a tiny scene with VTK's `window` class in a child process. None if it worked, else what failed."""
    env = dict(os.environ, **{ENV: window})
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                           timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return f"no answer within {timeout:g} s"
    if r.returncode < 0:
        try:
            sig = signal.Signals(-r.returncode).name
        except ValueError:
            sig = f"signal {-r.returncode}"
        return f"VTK crashed ({sig})"
    words = next((line.split() for line in r.stdout.splitlines() if line.startswith("taisph-probe")), None)
    if r.returncode != 0 or words is None:
        tail = [line.strip() for line in r.stderr.splitlines() if line.strip()]
        return f"exit code {r.returncode}: {tail[-1] if tail else 'no message'}"
    name, w, h, drawn = words[1], int(words[2]), int(words[3]), words[4] == "1"
    if name != window:
        return f"VTK made a {name} instead"
    if (w, h) != (40, 30) or not drawn:
        return f"it rendered a blank or {w}x{h} picture instead of a 40x30 one"
    return None


def offscreen_backend(*, refresh: bool = False, timeout: float = PROBE_TIMEOUT_S) -> Backend:
    """Which VTK render window draws off screen in this environment: `Backend(window, reason)`, window None
    where none does. Probed once per process in child processes (VTK segfaults rather than raise); a
    ``VTK_DEFAULT_OPENGL_WINDOW`` already set is tried first, then EGL, then OSMesa."""
    if "answer" in _cache and not refresh:
        return _cache["answer"]
    if importlib.util.find_spec("pyvista") is None:
        answer = Backend(None, "pyvista is not installed: pip install pyvista (or pip install -e '.[render]')")
    else:
        candidates = list(WINDOWS)
        preset = os.environ.get(ENV)
        if preset and preset not in [w for w, _, _ in WINDOWS]:
            candidates.insert(0, (preset, preset, ""))
        elif preset:
            candidates.sort(key=lambda c: c[0] != preset)
        failures = []
        answer = None
        for window, label, _ in candidates:
            why = _probe(window, timeout)
            if why is None:
                answer = Backend(window, f"{label} ({window}) renders off screen")
                break
            failures.append(f"{label} ({window}): {why}")
        if answer is None:
            answer = Backend(None, "pyvista is installed but no off-screen OpenGL backend works ("
                             + "; ".join(failures) + "). Install Mesa's EGL (Debian/Ubuntu: apt-get install "
                             f"{WINDOWS[0][2]}) or OSMesa (apt-get install {WINDOWS[1][2]})")
    _cache["answer"] = answer
    return answer


def _pyvista():
    """Import pyvista with the window class that the probe chose; RenderBackendError where none works."""
    backend = offscreen_backend()
    if backend.window is None:
        raise RenderBackendError(f"cannot render off screen: {backend.reason}")
    os.environ[ENV] = backend.window  # read by VTK when it makes a window, so set before any Plotter
    import pyvista

    return pyvista


def _clim(values: np.ndarray, given, *, from_zero: bool = False) -> tuple[float, float]:
    if given is not None:
        lo, hi = map(float, given)
    elif values.size:
        lo, hi = (0.0 if from_zero else float(values.min())), float(values.max())
    else:
        lo, hi = 0.0, 1.0
    if not hi > lo:  # a uniform field (still water's speed at t = 0): one colour, a readable bar
        hi = lo + max(abs(lo), 1.0) * 1e-3
    return lo, hi


def _label_format(clim) -> str:
    """Fixed decimals for the scalar bar's labels: three significant digits of the range."""
    span = clim[1] - clim[0]
    decimals = max(0, 2 - int(np.floor(np.log10(span)))) if span > 0 else 3
    return f"%.{decimals}f"


def _front_camera(plotter, lo, hi, window_size, y_camera):
    """Parallel view along +y framing the box [lo, hi] (x, z used) in the part of the window left of the
    scalar bar and below the title."""
    w, h = window_size
    aspect = w / h
    region_x, region_z = (0.02, 0.80), (0.05, 0.88)  # fractions of the window that the tank may fill
    size_x, size_z = hi[0] - lo[0], hi[2] - lo[2]
    scale = 0.5 * max(size_z / (region_z[1] - region_z[0]),
                      size_x / ((region_x[1] - region_x[0]) * aspect))  # half the visible height
    view_w, view_h = 2 * scale * aspect, 2 * scale
    cx = 0.5 * (lo[0] + hi[0]) - (0.5 * sum(region_x) - 0.5) * view_w
    cz = 0.5 * (lo[2] + hi[2]) - (0.5 * sum(region_z) - 0.5) * view_h
    cam = plotter.camera
    cam.parallel_projection = True
    cam.focal_point = (cx, y_camera + 1.0, cz)
    cam.position = (cx, y_camera - 10.0 * max(size_x, size_z), cz)
    cam.up = (0.0, 0.0, 1.0)
    cam.parallel_scale = scale
    plotter.reset_camera_clipping_range()


def _perspective_camera(plotter, lo, hi):
    center = 0.5 * (np.asarray(lo) + np.asarray(hi))
    radius = 0.5 * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    direction = np.array([-0.55, -1.0, 0.6])
    direction /= np.linalg.norm(direction)
    cam = plotter.camera
    cam.parallel_projection = False
    cam.view_angle = 30.0
    distance = 0.95 * radius / np.tan(np.radians(cam.view_angle / 2))
    shift = np.array([0.07, 0.0, 0.0]) * radius  # leave room for the scalar bar on the right
    cam.focal_point = tuple(center + shift)
    cam.position = tuple(center + shift + distance * direction)
    cam.up = (0.0, 0.0, 1.0)
    plotter.reset_camera_clipping_range()


def _picture(pv, file, points, values, solid, fluid, *, dx, field, view, title, clim, window_size, box):
    """Draw one picture and save it; the plotter is closed here (one left open at exit prints noise)."""
    label, cmap = FIELDS[field]
    font = max(8, round(14 * window_size[1] / 800))
    plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
    try:
        plotter.set_background("white")
        lo, hi = box
        common = dict(style="points_gaussian", emissive=False, render_points_as_spheres=True, point_size=1.0)
        if solid.any():
            actor = plotter.add_mesh(pv.PolyData(points[solid]), color=WALL_GREY, **common)
            actor.mapper.scale_factor = 0.5 * dx  # the splat radius, in m
        if fluid.any():
            cloud = pv.PolyData(points[fluid])
            cloud[label] = values[fluid]
            bar = dict(title=label, color="black", vertical=True, position_x=0.84, position_y=0.1, width=0.06,
                       height=0.75, title_font_size=font, label_font_size=font, n_labels=6,
                       fmt=_label_format(clim))
            actor = plotter.add_mesh(cloud, scalars=label, cmap=cmap, clim=clim, scalar_bar_args=bar, **common)
            actor.mapper.scale_factor = 0.5 * dx
            plotter.scalar_bars[label].SetVerticalTitleSeparation(font)  # keeps the top label off the title
        plotter.add_text(title, position="upper_left", font_size=font, color="black")
        if view == "front":
            _front_camera(plotter, lo, hi, window_size, float(points[:, 1].min()) if len(points) else 0.0)
        else:
            _perspective_camera(plotter, lo, hi)
        plotter.screenshot(str(file))
    finally:
        plotter.close()
    return file


def render_snapshot(path, time: float | None = None, out_dir=".", *, fields=("pressure", "speed"),
                    views=None, window_size=(1200, 800), clim: dict | None = None,
                    section_y: float | None = None, region=None, tag: str = "") -> list[Path]:
    """PNG pictures of the snapshot nearest `time` (s; default the last) of run file `path`, one per field and
    view, written to `out_dir` as `<run>_t<time>_<field>_<view>.png`. Returns their paths.

    fields: any of "pressure" (Pa), "speed" (m/s). views: "perspective" and "front" in 3D (default both),
    "front" in 2D (the default; the vertical plane is the whole picture). clim: {field: (lo, hi)} to fix a
    colour range (default the fluid's range in this snapshot; from 0 for the speed). section_y: the y (m) of
    the front view's section in 3D (default the middle of the tank). region: (lo, hi) (m, the scene's
    coordinates) to draw only the particles inside that box, e.g. the water around a plate. tag: added to the
    file names (`<run>_<tag>_t...`).

    Raises ValueError for bad input (no such file, no snapshots, a time outside the run) and
    RenderBackendError (a RuntimeError) where nothing renders off screen, both before anything is drawn."""
    from .io import read_snapshot
    from .vtk import to_3d, run_with_snapshots

    fields = tuple(fields)
    for f in fields:
        if f not in FIELDS:
            raise ValueError(f"field {f!r} is not known: choose from {', '.join(FIELDS)}")
    w, h = (int(s) for s in window_size)
    if w < 16 or h < 16:
        raise ValueError(f"window_size {tuple(window_size)} is too small: use at least 16 x 16 pixels")
    run = run_with_snapshots(path)
    scene = run.scene
    dim = scene.dim
    views = ("perspective", "front") if views is None and dim == 3 else ("front",) if views is None else views
    views = tuple(views)
    for v in views:
        if v not in VIEWS:
            raise ValueError(f"view {v!r} is not known: choose from {', '.join(VIEWS)}")
        if v == "perspective" and dim == 2:
            raise ValueError("a 2D run has only the front view (the vertical plane)")
    snap = read_snapshot(path, None if time is not None else -1, time=time)  # ValueError for a time outside
    pv = _pyvista()  # RenderBackendError before any work where nothing renders

    points = to_3d(snap["x"], dim).astype(np.float64)
    kind = np.asarray(snap["kind"])
    fluid = kind == Kind.FLUID
    speed = np.linalg.norm(np.asarray(snap["v"], np.float64), axis=1)
    values = {"pressure": np.asarray(snap["p"], np.float64), "speed": speed}
    inside = np.ones(len(points), bool)
    if region is not None:
        r_lo, r_hi = (np.asarray(v, float) for v in region)
        if r_lo.shape != (dim,) or r_hi.shape != (dim,) or not np.all(r_hi > r_lo):
            raise ValueError(f"region={region!r} must be (lo, hi) with {dim} coordinates each and hi > lo (m)")
        inside = np.all((snap["x"] >= r_lo) & (snap["x"] <= r_hi), axis=1)
        if not inside.any():
            raise ValueError(f"region={region!r} holds no particle of the snapshot at t = {snap['t']:.3f} s")
    lo = points[inside].min(axis=0) - 0.5 * scene.dx
    hi = points[inside].max(axis=0) + 0.5 * scene.dx
    tank_lo = to_3d(np.asarray([scene.tank.lo]), dim)[0]
    variant = run.attrs.get("variant", scene.numerics.kernel_gradient)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = Path(path).stem
    files = []
    if tag:
        stem = f"{stem}_{tag}"
    for view in views:
        keep = inside.copy()
        if dim == 3 and view == "front":
            y0 = 0.5 * (scene.tank.lo[1] + scene.tank.hi[1]) if section_y is None else float(section_y)
            keep &= points[:, 1] >= y0 - 1e-9 * max(1.0, abs(y0))
            keep &= ~((kind == Kind.WALL) & (points[:, 1] > scene.tank.hi[1]))  # the back wall hides nothing
        elif dim == 3:  # perspective: leave out the tank walls between the camera and the water
            keep &= ~((kind == Kind.WALL) & ((points[:, 0] < tank_lo[0]) | (points[:, 1] < tank_lo[1])))
        if not keep.any():
            raise ValueError(f"nothing to draw in the {view} view: region={region!r} and section_y={section_y!r} "
                             f"leave no particle")
        for field in fields:
            where = "" if dim == 2 or view == "perspective" else f", section y = {points[keep, 1].min():.3g} m"
            title = (f"{scene.name} ({variant}, {dim}D)  t = {snap['t']:.3f} s  {field}{where}")
            lim = _clim(values[field][fluid & keep], (clim or {}).get(field), from_zero=field == "speed")
            file = out_dir / f"{stem}_t{snap['t']:.4f}_{field}_{view}.png"
            files.append(_picture(pv, file, points[keep], values[field][keep], ~fluid[keep], fluid[keep],
                                  dx=scene.dx, field=field, view=view, title=title, clim=lim,
                                  window_size=(w, h), box=(lo, hi)))
    return files
