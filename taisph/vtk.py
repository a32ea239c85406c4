"""ParaView files from run files: one VTK XML PolyData (.vtp) per snapshot and a .pvd collection of them.

Written with numpy and the standard library only (no VTK needed, so it works where VTK is not installed): XML
headers and the arrays as appended raw binary (little-endian, UInt64 headers), each array zlib-compressed by
default. The format is VTK's "XML File Formats" (vtk.org/Wiki/VTK_XML_Formats); ParaView, VTK and pyvista read
it back exactly (tested).

Coordinates are always 3D in the files, with the vertical on z as in a 3D run, so the two kinds of run look
alike in ParaView: a 2D run's (x, z) particle is written at (x, 0, z) and its velocity (u, w) as (u, 0, w).

Point data (one value per particle, generation order):
    pressure  Pa      (gauge, 0 at the free surface)
    velocity  m/s     3 components
    speed     m/s     |velocity|
    density   kg/m^3
    kind      taisph.kinds.Kind as Int8 (0 fluid, 1 wall, 2 moving wall, 3 plate)
Field data: TimeValue (s, ParaView shows it as the time) and step.
"""
from __future__ import annotations

import os
import xml.sax.saxutils as _sax
import zlib
from pathlib import Path

import numpy as np

from .io import Run, read_run, read_snapshot

BLOCK = 1 << 20  # bytes of uncompressed data per zlib block
_VTK_TYPES = {
    np.dtype("<f4"): "Float32", np.dtype("<f8"): "Float64", np.dtype("int8"): "Int8", np.dtype("uint8"): "UInt8",
    np.dtype("<i4"): "Int32", np.dtype("<i8"): "Int64",
}


def to_3d(a: np.ndarray, dim: int) -> np.ndarray:
    """Points or vectors (N, dim) as (N, 3) with the vertical on z: a 2D (x, z) becomes (x, 0, z)."""
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] != dim or dim not in (2, 3):
        raise ValueError(f"expected an (N, {dim}) array for a {dim}D run, got shape {a.shape}")
    if dim == 3:
        return a
    out = np.zeros((a.shape[0], 3), a.dtype)
    out[:, 0], out[:, 2] = a[:, 0], a[:, 1]
    return out


def snapshot_point_data(snap: dict, dim: int) -> tuple[np.ndarray, dict]:
    """The points (N, 3) and the point-data arrays of a snapshot (as `io.read_snapshot` returns it)."""
    velocity = to_3d(snap["v"], dim)
    data = {
        "pressure": np.asarray(snap["p"]),
        "velocity": velocity,
        "speed": np.linalg.norm(velocity, axis=1).astype(velocity.dtype),
        "density": np.asarray(snap["rho"]),
        "kind": np.asarray(snap["kind"], np.int8),
    }
    return to_3d(snap["x"], dim), data


def _encode(a: np.ndarray, compress: bool) -> bytes:
    raw = a.tobytes()
    if not compress:
        return np.uint64(len(raw)).tobytes() + raw
    blocks = [zlib.compress(raw[i:i + BLOCK]) for i in range(0, len(raw), BLOCK)]
    header = [len(blocks), BLOCK, len(raw) % BLOCK] + [len(b) for b in blocks]  # last block: 0 means full
    return np.asarray(header, "<u8").tobytes() + b"".join(blocks)


def write_vtp(path, points: np.ndarray, point_data: dict | None = None, field_data: dict | None = None, *,
              compress: bool = True, verts: bool = True) -> Path:
    """Write points (N, 3) with point data {name: (N,) or (N, k) array} as a VTK XML PolyData file. `verts`
    adds one vertex cell per point, so that ParaView's Surface representation shows the particles."""
    points = np.asarray(points)
    n = points.shape[0]
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be an (N, 3) array, got shape {points.shape}")
    arrays = []  # (section, name, array) in the order they are appended

    def add(section, name, a):
        a = np.ascontiguousarray(a)
        a = a.astype(a.dtype.newbyteorder("<"), copy=False)
        if a.dtype not in _VTK_TYPES:
            raise ValueError(f"array {name!r} has dtype {a.dtype}, which has no VTK type here")
        arrays.append((section, name, a))

    for name, a in (field_data or {}).items():
        add("FieldData", name, np.atleast_1d(a))
    for name, a in (point_data or {}).items():
        a = np.asarray(a)
        if a.shape[0] != n or a.ndim > 2:
            raise ValueError(f"point array {name!r} has shape {a.shape}; expected ({n},) or ({n}, k)")
        add("PointData", name, a)
    add("Points", None, points)
    if verts:
        add("Verts", "connectivity", np.arange(n, dtype=np.int64))
        add("Verts", "offsets", np.arange(1, n + 1, dtype=np.int64))  # end of each cell (file version 1.0)

    blobs, offset, tags = [], 0, {}
    for section, name, a in arrays:
        blob = _encode(a, compress)
        comps = 1 if a.ndim == 1 else a.shape[1]
        attrs = f'type="{_VTK_TYPES[a.dtype]}"'
        if name is not None:
            attrs += f" Name={_sax.quoteattr(name)}"
        if section == "FieldData":
            attrs += f' NumberOfTuples="{a.shape[0]}"'
        else:
            attrs += f' NumberOfComponents="{comps}"'
        tags.setdefault(section, []).append(f'<DataArray {attrs} format="appended" offset="{offset}"/>')
        blobs.append(blob)
        offset += len(blob)

    def block(section, indent, extra=""):
        if section not in tags:
            return ""
        inner = "".join(f"{indent}  {t}\n" for t in tags[section])
        return f"{indent}<{section}{extra}>\n{inner}{indent}</{section}>\n"

    pd_attrs = ""
    names = [nm for sec, nm, _ in arrays if sec == "PointData"]
    if "pressure" in names:
        pd_attrs += ' Scalars="pressure"'
    if "velocity" in names:
        pd_attrs += ' Vectors="velocity"'
    compressor = ' compressor="vtkZLibDataCompressor"' if compress else ""
    head = (
        '<?xml version="1.0"?>\n'
        f'<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64"{compressor}>\n'
        "  <PolyData>\n"
        + block("FieldData", "    ")
        + f'    <Piece NumberOfPoints="{n}" NumberOfVerts="{n if verts else 0}" NumberOfLines="0" '
          'NumberOfStrips="0" NumberOfPolys="0">\n'
        + block("PointData", "      ", pd_attrs)
        + block("Points", "      ")
        + block("Verts", "      ")
        + "    </Piece>\n  </PolyData>\n"
        '  <AppendedData encoding="raw">\n   _'
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        f.write(head.encode())
        for blob in blobs:
            f.write(blob)
        f.write(b"\n  </AppendedData>\n</VTKFile>\n")
    return path


def write_snapshot(path, snap: dict, dim: int, *, compress: bool = True) -> Path:
    """One snapshot (as `io.read_snapshot` returns it) of a `dim`-D run as a .vtp file."""
    points, data = snapshot_point_data(snap, dim)
    field = {"TimeValue": np.float64(snap["t"]), "step": np.int64(snap["step"])}
    return write_vtp(path, points, data, field, compress=compress)


def write_pvd(path, entries) -> Path:
    """A ParaView collection: `entries` are (time in s, file) pairs; files are written relative to the .pvd."""
    path = Path(path)
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for t, file in entries:
        rel = os.path.relpath(Path(file), path.parent).replace(os.sep, "/")
        lines.append(f'    <DataSet timestep="{float(t)!r}" group="" part="0" file={_sax.quoteattr(rel)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path


def run_with_snapshots(path) -> Run:
    """`io.read_run`, with a ValueError that says what is wrong for a missing file or a run without snapshots."""
    if not Path(path).is_file():
        raise ValueError(f"{path}: no such run file")
    run = read_run(path)
    if len(run.snapshot_t) == 0:
        raise ValueError(f"{path} holds no particle snapshots: run it with a snapshot interval "
                         "(Simulation.run(snapshot_every=...))")
    return run


def export_run(path, out_dir, *, compress: bool = True, stem: str | None = None) -> Path:
    """Every snapshot of a run file as `out_dir/<stem>_<index>.vtp`, and `out_dir/<stem>.pvd` listing them with
    their times (open the .pvd in ParaView to play the run). `stem` defaults to the run file's name. Returns the
    .pvd's path."""
    run = run_with_snapshots(path)
    out_dir = Path(out_dir)
    stem = Path(path).stem if stem is None else stem
    width = max(4, len(str(len(run.snapshot_t) - 1)))
    entries = []
    for i in range(len(run.snapshot_t)):
        snap = read_snapshot(path, i)
        file = write_snapshot(out_dir / f"{stem}_{i:0{width}d}.vtp", snap, run.scene.dim, compress=compress)
        entries.append((snap["t"], file))
    return write_pvd(out_dir / f"{stem}.pvd", entries)
