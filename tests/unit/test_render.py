"""VTK export (no VTK needed), off-screen renders (skipped where nothing renders off screen) and their CLI."""
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import h5py
import numpy as np
import pytest

from taisph import render, scenes
from taisph.io import read_run, read_snapshot
from taisph.kinds import Kind
from taisph.vtk import export_run, write_snapshot

ENV = dict(os.environ, TI_SKIP_VERSION_CHECK="ON")
_VTK_DTYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "i1", "UInt8": "u1", "Int32": "<i4", "Int64": "<i8"}


def _make_run(path, **kw):
    from taisph.simulation import Simulation

    Simulation(scenes.hydrostatic(t_end=0.2, dx=0.1, **kw)).run(out=path, snapshot_every=0.1)
    return path


@pytest.fixture(scope="module")
def run2d(tmp_path_factory, backend):
    return _make_run(tmp_path_factory.mktemp("render") / "still2d.h5", dim=2)


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    """A 3D run file written without running (a 3D Simulation compiles for 20-30 s here): the scene's particles
    with the hydrostatic pressure and a made-up velocity, at two snapshot times, through the run-file writer."""
    from taisph.geometry import build_particles
    from taisph.io import RunWriter

    scene = scenes.hydrostatic(dim=3, dx=0.1, width=0.4, t_end=0.2)
    data = build_particles(scene)
    x, kind = data.x, data.kind
    depth, rho0 = scene.fluid[0].hi[2], 1000.0
    path = tmp_path_factory.mktemp("render") / "still3d.h5"
    writer = RunWriter(path, scene, {"arch": "cpu", "precision": "f64"}, {}, kinds=kind)
    for step, t in enumerate((0.0, 0.1)):
        v = 0.01 * t * np.sin(np.pi * x[:, ::-1]) * (kind == Kind.FLUID)[:, None]
        fields = {"x": x + v * t, "v": v, "p": rho0 * 9.81 * np.maximum(depth - x[:, 2], 0.0),
                  "rho": np.full(len(x), rho0)}
        writer.add_snapshot(t, step, float(np.abs(v).max()), fields)
    writer.close()
    return path


@pytest.fixture(scope="module")
def no_snapshots(run2d, tmp_path_factory):
    """A copy of the 2D run file whose snapshot list is cut to nothing."""
    path = tmp_path_factory.mktemp("render") / "bare.h5"
    shutil.copy(run2d, path)
    with h5py.File(path, "a", libver="latest") as f:
        f["snapshots"]["t"].resize((0,))
    return path


@pytest.fixture(scope="module")
def offscreen():
    backend = render.offscreen_backend()
    if backend.window is None:
        pytest.skip(f"no off-screen rendering here: {backend.reason}")
    return backend


def read_vtp(path) -> dict:
    """A minimal reader of the files taisph.vtk writes (appended raw data, optionally zlib): {name: array},
    the points under "Points"."""
    raw = Path(path).read_bytes()
    start = raw.index(b'<AppendedData encoding="raw">')
    base = raw.index(b"_", start) + 1
    header = raw[:start].decode()
    compressed = 'compressor="vtkZLibDataCompressor"' in header
    out = {}
    for tag in re.findall(r"<DataArray ([^>]*)/>", header):
        a = dict(re.findall(r'(\w+)="([^"]*)"', tag))
        pos = base + int(a["offset"])
        if compressed:
            nblocks = int(np.frombuffer(raw, "<u8", 1, pos)[0])
            sizes = np.frombuffer(raw, "<u8", 3 + nblocks, pos)[3:]
            pos += 8 * (3 + nblocks)
            data = b""
            for s in sizes:
                data += zlib.decompress(raw[pos:pos + int(s)])
                pos += int(s)
        else:
            nbytes = int(np.frombuffer(raw, "<u8", 1, pos)[0])
            data = raw[pos + 8:pos + 8 + nbytes]
        arr = np.frombuffer(data, _VTK_DTYPES[a["type"]])
        comps = int(a.get("NumberOfComponents", 1))
        out[a.get("Name", "Points")] = arr.reshape(-1, comps) if comps > 1 else arr
    return out


def expected_arrays(snap, dim):
    x, v = snap["x"], snap["v"]
    if dim == 2:  # (x, z) -> (x, 0, z)
        x = np.column_stack([x[:, 0], np.zeros(len(x)), x[:, 1]])
        v = np.column_stack([v[:, 0], np.zeros(len(v)), v[:, 1]])
    return {"Points": x, "velocity": v, "pressure": snap["p"], "density": snap["rho"], "kind": snap["kind"],
            "speed": np.linalg.norm(v, axis=1)}


def test_pvd_lists_every_snapshot_with_its_time(run2d, tmp_path):
    pvd = export_run(run2d, tmp_path / "vtk")
    sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    times = read_run(run2d).snapshot_t
    assert len(times) == 3 and len(sets) == len(times)
    assert [float(d.get("timestep")) for d in sets] == list(times)  # written with repr: exact
    for i, d in enumerate(sets):
        file = pvd.parent / d.get("file")
        assert file.is_file()
        assert read_vtp(file)["TimeValue"][0] == times[i]


@pytest.mark.parametrize("compress", [True, False], ids=["zlib", "raw"])
@pytest.mark.parametrize("dim", [2, 3])
def test_vtp_arrays_equal_the_snapshot_and_2d_lies_in_the_vertical_plane(run2d, run3d, tmp_path, dim, compress):
    path = run2d if dim == 2 else run3d
    snap = read_snapshot(path, 1)
    arrays = read_vtp(write_snapshot(tmp_path / "s.vtp", snap, dim, compress=compress))
    for name, want in expected_arrays(snap, dim).items():
        np.testing.assert_array_equal(arrays[name], want, err_msg=name)
    assert arrays["step"][0] == snap["step"]
    np.testing.assert_array_equal(arrays["connectivity"], np.arange(len(snap["p"])))
    if dim == 2:
        assert not arrays["Points"][:, 1].any()


def test_pyvista_reads_the_export_back_exactly(run2d, run3d, tmp_path):
    pv = pytest.importorskip("pyvista", reason="pyvista is not installed (pip install pyvista): round trip "
                                               "through VTK's own reader not checked")
    for dim, path in ((2, run2d), (3, run3d)):
        pvd = export_run(path, tmp_path / f"vtk{dim}", compress=dim == 3)
        reader = pv.get_reader(str(pvd))
        times = read_run(path).snapshot_t
        assert reader.time_values == list(times)
        snap = read_snapshot(path, -1)
        mesh = pv.read(str(pvd.parent / f"{Path(path).stem}_{len(times) - 1:04d}.vtp"))
        want = expected_arrays(snap, dim)
        np.testing.assert_array_equal(mesh.points, want.pop("Points"))
        for name, value in want.items():
            np.testing.assert_array_equal(mesh.point_data[name], value, err_msg=name)
        assert mesh.n_verts == mesh.n_points == len(snap["p"])
        assert mesh.field_data["TimeValue"][0] == snap["t"]


def test_offscreen_backend_names_a_window_or_what_to_install_and_is_cached():
    first = render.offscreen_backend()
    assert render.offscreen_backend() is first
    if first.window is None:
        assert "pip install pyvista" in first.reason or "apt-get install" in first.reason, first.reason
    else:
        assert first.window in ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow", os.environ.get(render.ENV))


def test_a_crashing_probe_is_reported_with_what_to_install(monkeypatch):
    monkeypatch.setattr(render, "_cache", {})
    monkeypatch.setattr(render, "_PROBE", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    monkeypatch.delenv(render.ENV, raising=False)
    if render.importlib.util.find_spec("pyvista") is None:
        pytest.skip("pyvista is not installed (pip install pyvista): the probe is not run at all")
    backend = render.offscreen_backend(timeout=30)
    assert backend.window is None
    assert "vtkEGLRenderWindow): VTK crashed (SIGSEGV)" in backend.reason
    assert "apt-get install libegl1 libgl1-mesa-dri" in backend.reason and "libosmesa6" in backend.reason


def test_render_without_a_backend_raises_naming_the_install_before_any_work(run2d, tmp_path, monkeypatch):
    monkeypatch.setitem(render._cache, "answer", render.Backend(None, "pyvista is not installed: pip install "
                                                                      "pyvista"))
    with pytest.raises(render.RenderBackendError, match="pip install pyvista"):
        render.render_snapshot(run2d, None, tmp_path / "png")
    assert not (tmp_path / "png").exists()


def _picture_stats(file):
    from PIL import Image

    img = np.asarray(Image.open(file).convert("RGB")).astype(int)
    colours = len(np.unique(img.reshape(-1, 3), axis=0))
    saturated = (img.max(axis=2) - img.min(axis=2)) > 40  # colour-mapped; white, grey walls and text are not
    return img.shape[1::-1], colours, saturated.mean()


@pytest.mark.parametrize("dim", [2, 3])
def test_render_writes_coloured_pictures_of_the_requested_size(run2d, run3d, tmp_path, offscreen, dim):
    files = render.render_snapshot(run2d if dim == 2 else run3d, 0.1, tmp_path, window_size=(600, 400))
    views = ("front",) if dim == 2 else ("perspective", "front")
    assert sorted(tuple(f.stem.rsplit("_", 2)[1:]) for f in files) == sorted(
        (field, view) for field in ("pressure", "speed") for view in views)
    for file in files:
        size, colours, fluid = _picture_stats(file)
        assert size == (600, 400), file.name
        assert colours > 30, f"{file.name}: {colours} colours, a blank picture"
        assert 0.05 < fluid < 0.6, f"{file.name}: colour-mapped pixels cover {fluid:.1%} of the picture"


def test_render_rejects_a_time_outside_the_run_and_an_unknown_field(run2d, tmp_path):
    with pytest.raises(ValueError, match="outside the snapshots"):
        render.render_snapshot(run2d, 5.0, tmp_path)
    with pytest.raises(ValueError, match="choose from pressure, speed"):
        render.render_snapshot(run2d, None, tmp_path, fields=("vorticity",))


def cli(*args):
    return subprocess.run([sys.executable, "-m", "taisph", *map(str, args)], capture_output=True, text=True,
                          timeout=300, env=ENV)


def test_cli_vtk_writes_the_collection(run2d, tmp_path):
    out = cli("vtk", run2d, "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    pvd = Path(out.stdout.splitlines()[-1])
    assert pvd == tmp_path / "still2d.pvd" and len(ET.parse(pvd).getroot().findall("./Collection/DataSet")) == 3


def test_cli_render_draws_the_last_snapshot_at_the_default_size(run2d, tmp_path, offscreen):
    out = cli("render", run2d, "--out", tmp_path, "--field", "pressure")
    assert out.returncode == 0, out.stderr
    files = [Path(line) for line in out.stdout.splitlines() if line.endswith(".png")]
    t_last = read_run(run2d).snapshot_t[-1]
    assert [f.name for f in files] == [f"still2d_t{t_last:.4f}_pressure_front.png"]
    size, colours, fluid = _picture_stats(files[0])
    assert size == (1200, 800) and colours > 30 and fluid > 0.05


@pytest.mark.parametrize("case", ["missing file", "no snapshots", "time outside the run"])
def test_cli_bad_input_is_exit_2_with_a_one_line_message(run2d, no_snapshots, tmp_path, case):
    command, want = {
        "missing file": (("vtk", tmp_path / "nope.h5", "--out", tmp_path), "no such run file"),
        "no snapshots": (("vtk", no_snapshots, "--out", tmp_path), "holds no particle snapshots"),
        "time outside the run": (("render", run2d, "--time", "7", "--out", tmp_path), "outside the snapshots"),
    }[case]
    out = cli(*command)
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.startswith("taisph: error:")]
    assert len(lines) == 1 and want in lines[0] and "Traceback" not in out.stderr, out.stderr
    assert not list(tmp_path.glob("*.vtp")) and not list(tmp_path.glob("*.png"))
