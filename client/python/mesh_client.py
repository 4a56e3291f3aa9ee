#!/usr/bin/python3
"""Meshes a NIfTI label volume on an mmt-server: a short, complete client in Python.

Usage: mesh_client.py HOST:PORT INPUT.nii[.gz] OUT_PREFIX [--volume] [--smooth N
                      [--smooth-method sinc|taubin|laplacian] [--pass-band K] [--max-move D]]
                      [--simplify F | --target-triangles N] [--fe [--fe-max-edge MM]
                      [--fe-quality Q]] [--mesh-encoding compact|plain] [--proto-dir DIR]

Writes OUT_PREFIX_surface.vtk (the interface mesh: one triangle per interface piece, cell
data "labels" with the two regions it separates) and, with --volume, OUT_PREFIX_volume.vtk
(tetrahedra, cell data "region"), with --fe, OUT_PREFIX_fe.vtk (the server's finite-element mesh
of the surface written: tetrahedra, cell data "region"). Prints the server's summary.

Needs Debian's python3-grpcio, python3-grpc-tools (stubs are compiled from the .proto at
start-up), python3-nibabel (to read NIfTI) and, for the compact mesh encoding (the default
when it is installed: a fraction of the bytes), python3-zstandard.
"""
import argparse
import importlib
import os
import sys
import tempfile
import zlib

import grpc
import numpy as np
from grpc_tools import protoc

try:
    import zstandard
except ImportError:
    zstandard = None

HERE = os.path.dirname(os.path.abspath(__file__))


def load_stubs(proto_dir):
    """Compiles mmt/v1/mesh_service.proto into a temporary package and imports it."""
    out = tempfile.mkdtemp(prefix="mmt_stubs_")
    source = os.path.join(proto_dir, "mmt", "v1", "mesh_service.proto")
    if protoc.main(["protoc", f"-I{proto_dir}", f"--python_out={out}", f"--grpc_python_out={out}",
                    source]) != 0:
        sys.exit(f"cannot compile {source}")
    sys.path.insert(0, out)
    return (importlib.import_module("mmt.v1.mesh_service_pb2"),
            importlib.import_module("mmt.v1.mesh_service_pb2_grpc"))


def read_nifti(path):
    """Labels (x fastest), dims, spacing, origin and direction in ITK's LPS convention."""
    import nibabel
    image = nibabel.load(path)
    data = np.asanyarray(image.dataobj)
    if data.ndim != 3:
        sys.exit(f"{path}: {data.ndim} dimensions, a label volume has 3")
    if data.dtype.kind == "f":
        if not np.all(np.equal(np.mod(data, 1), 0)):
            sys.exit(f"{path}: floating-point voxels that are not whole numbers")
        data = data.astype(np.int32)
    if data.dtype == np.int8:
        data = data.astype(np.int16)
    if data.dtype not in (np.uint8, np.uint16, np.int16, np.int32):
        data = data.astype(np.int32)
    spacing = [float(z) for z in image.header.get_zooms()[:3]]
    affine = image.affine  # RAS
    direction = affine[:3, :3] / np.array(spacing)
    lps = np.diag([-1.0, -1.0, 1.0])
    return data, list(data.shape), spacing, list(lps @ affine[:3, 3]), list((lps @ direction).ravel())


def requests(pb, data, dims, spacing, origin, direction, options, encoding):
    label_type = {np.dtype(np.uint8): pb.LABEL_TYPE_UINT8, np.dtype(np.uint16): pb.LABEL_TYPE_UINT16,
                  np.dtype(np.int16): pb.LABEL_TYPE_INT16, np.dtype(np.int32): pb.LABEL_TYPE_INT32}
    header = pb.VolumeHeader(dims=dims, spacing=spacing, origin=origin, direction=direction,
                             label_type=label_type[data.dtype], codec=pb.CODEC_DEFLATE,
                             options=options, mesh_encoding=encoding)
    yield pb.MeshRequest(header=header)
    little = data.astype(data.dtype.newbyteorder("<"), copy=False)
    per_slab = max(1, (4 << 20) // (dims[0] * dims[1] * data.dtype.itemsize))
    for k in range(0, dims[2], per_slab):
        n = min(per_slab, dims[2] - k)
        raw = little[:, :, k:k + n].tobytes(order="F")  # x fastest, then y, then z
        yield pb.MeshRequest(slab=pb.Slab(first_slice=k, slice_count=n, data=zlib.compress(raw, 6)))


def unpack(data, values, dtype):
    """A packed array (see MeshEncoding in the .proto): zstd frame of byte planes -> residuals."""
    width = np.dtype(dtype).itemsize
    raw = zstandard.ZstdDecompressor().decompress(data, max_output_size=values * width)
    planes = np.frombuffer(raw, np.uint8)
    if planes.size != values * width:
        sys.exit(f"a packed array holds {planes.size} bytes, {values * width} expected")
    return np.ascontiguousarray(planes.reshape(width, values).T).view(dtype).ravel()


def unzigzag(z):
    return (z >> np.uint32(1)) ^ (np.uint32(0) - (z & np.uint32(1)))


def unpack_grid(data, n):
    """int32 (n, 3) grid points: per-coordinate deltas from the previous vertex."""
    deltas = unzigzag(unpack(data, 3 * n, "<u4")).reshape(n, 3)
    return np.cumsum(deltas, axis=0, dtype=np.uint32).view(np.int32)


def unpack_positions(data, n):
    """float64 (n, 3) positions: bit patterns XOR the previous vertex's."""
    return np.bitwise_xor.accumulate(unpack(data, 3 * n, "<u8").reshape(n, 3), axis=0).view("<f8")


def unpack_ids(data, n, width):
    """int32 (n, width) vertex ids: the first against the previous first, the rest against it."""
    r = unzigzag(unpack(data, n * width, "<u4")).reshape(n, width)
    first = np.cumsum(r[:, 0], dtype=np.uint32)
    out = r + first[:, None]
    out[:, 0] = first
    return out.view(np.int32)


def unpack_labels(data, n, width):
    """int32 (n, width) labels: deltas from the previous element's."""
    r = unzigzag(unpack(data, n * width, "<u4")).reshape(n, width)
    return np.cumsum(r, axis=0, dtype=np.uint32).view(np.int32)


def grid_map(dims, spacing, origin, direction):
    """Grid points (twelfths of a voxel) to positions, with the server's arithmetic: origin +
    m[0] * x + m[1] * y + m[2] * z per row, m = direction * spacing / 12, in this order."""
    m = [direction[r * 3 + c] * spacing[c] / 12.0 for r in range(3) for c in range(3)]

    def positions(g):
        x, y, z = (g[:, a].astype(np.float64) for a in range(3))
        return np.stack([origin[r] + m[r * 3] * x + m[r * 3 + 1] * y + m[r * 3 + 2] * z for r in range(3)], axis=1)
    return positions


def vertex_block(b, to_positions):
    """A vertex block's float64 (n, 3) positions, plain or compact."""
    if b.count == 0:
        return np.frombuffer(b.positions, "<f8").reshape(-1, 3)
    if b.packed_positions:
        return unpack_positions(b.packed_positions, b.count)
    return to_positions(unpack_grid(b.packed_grid, b.count))


def element_block(vertices, data, count, packed_vertices, packed_data, width, data_width):
    """An element block's int32 ids (n, width) and labels (n, data_width), plain or compact."""
    if count == 0:
        return (np.frombuffer(vertices, "<i4").reshape(-1, width),
                np.frombuffer(data, "<i4").reshape(-1, data_width))
    return unpack_ids(packed_vertices, count, width), unpack_labels(packed_data, count, data_width)


def write_vtk(path, title, points, cells, cell_type, data_name, data):
    with open(path, "w") as f:
        f.write(f"# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET UNSTRUCTURED_GRID\n")
        f.write(f"POINTS {len(points)} double\n")
        np.savetxt(f, points, fmt="%.17g")
        width = cells.shape[1]
        f.write(f"CELLS {len(cells)} {len(cells) * (width + 1)}\n")
        np.savetxt(f, np.hstack([np.full((len(cells), 1), width), cells]), fmt="%d")
        f.write(f"CELL_TYPES {len(cells)}\n")
        np.savetxt(f, np.full(len(cells), cell_type), fmt="%d")
        f.write(f"CELL_DATA {len(cells)}\nSCALARS {data_name} int {data.shape[1]}\n"
                "LOOKUP_TABLE default\n")
        np.savetxt(f, data, fmt="%d")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("server")
    parser.add_argument("input")
    parser.add_argument("out_prefix")
    parser.add_argument("--volume", action="store_true", help="also the volume mesh (tetrahedra)")
    parser.add_argument("--smooth", type=int, default=0, help="smoothing iterations")
    parser.add_argument("--smooth-method", choices=["sinc", "taubin", "laplacian"], default="sinc",
                        help="sinc: windowed-sinc low pass, region volumes kept (default)")
    parser.add_argument("--pass-band", type=float, default=0.0,
                        help="sinc pass band in (0, 2); 0: the default, chosen from the iterations")
    parser.add_argument("--max-move", type=float, default=0.0,
                        help="mm each vertex may move; 0: one voxel; negative: no limit")
    parser.add_argument("--simplify", type=float, default=0, help="fraction of triangles to keep")
    parser.add_argument("--mesh-encoding", choices=["compact", "plain"],
                        default="compact" if zstandard else "plain",
                        help="how meshes come back (compact needs python3-zstandard)")
    parser.add_argument("--target-triangles", type=int, default=0,
                        help="number of triangles to keep (instead of --simplify)")
    parser.add_argument("--fe", action="store_true",
                        help="the finite-element mesh of the surface (TetGen on the server)")
    parser.add_argument("--fe-max-edge", type=float, default=0.0,
                        help="largest interior edge of the FE mesh, mm; 0: no bound")
    parser.add_argument("--fe-quality", type=float, default=0.0,
                        help="largest radius-edge ratio of the FE mesh; 0: the server's, 1.5")
    parser.add_argument("--preview", action="store_true",
                        help="the server's picture of the meshes -> OUT_PREFIX_preview.png")
    parser.add_argument("--proto-dir", default=os.path.join(HERE, "..", "..", "proto"))
    args = parser.parse_args()
    if args.mesh_encoding == "compact" and zstandard is None:
        sys.exit("--mesh-encoding compact needs python3-zstandard")

    pb, rpc = load_stubs(os.path.abspath(args.proto_dir))
    data, dims, spacing, origin, direction = read_nifti(args.input)
    options = pb.MeshOptions(surface=True, volume=args.volume, pure_tets=args.volume,
                             smoothing=pb.Smoothing(
                                 iterations=args.smooth,
                                 method={"sinc": pb.Smoothing.METHOD_SINC,
                                         "taubin": pb.Smoothing.METHOD_TAUBIN,
                                         "laplacian": pb.Smoothing.METHOD_LAPLACIAN}[args.smooth_method],
                                 pass_band=args.pass_band, max_move_mm=args.max_move))
    if args.preview:
        options.preview.width, options.preview.height = 1200, 800
    if args.fe:
        options.fe.volume = True
        options.fe.max_edge_mm = args.fe_max_edge
        options.fe.quality = args.fe_quality
    if args.simplify and args.target_triangles:
        parser.error("--simplify and --target-triangles: one level, one of them")
    if args.simplify:
        options.simplification.fractions.append(args.simplify)
    if args.target_triangles:
        options.simplification.target_triangles.append(args.target_triangles)

    # Blocks arrive in id order; level 1 is the simplified surface when one was asked for.
    surface = {"positions": [], "triangles": [], "labels": []}
    # Volume blocks: level 0 is the lattice volume mesh, level + 1 the FE mesh of surface level.
    volume = {"positions": [], "cells": [], "regions": []}
    fe = {"positions": [], "cells": [], "regions": []}
    level = 1 if args.simplify or args.target_triangles else 0
    encoding = pb.MESH_ENCODING_COMPACT if args.mesh_encoding == "compact" else pb.MESH_ENCODING_PLAIN
    to_positions = grid_map(dims, spacing, origin, direction)
    channel = grpc.insecure_channel(args.server, options=[("grpc.max_receive_message_length", 64 << 20)])
    stub = rpc.MeshServiceStub(channel)
    summary = None
    try:
        for r in stub.Mesh(requests(pb, data, dims, spacing, origin, direction, options, encoding)):
            kind = r.WhichOneof("kind")
            if kind == "progress":
                print(f"\r{r.progress.phase:9s} {100 * r.progress.fraction:5.1f} %", end="", file=sys.stderr)
            elif kind == "surface_vertices" and r.surface_vertices.level == level:
                surface["positions"].append(vertex_block(r.surface_vertices, to_positions))
            elif kind == "surface_triangles" and r.surface_triangles.level == level:
                b = r.surface_triangles
                ids, labels = element_block(b.vertices, b.labels, b.count, b.packed_vertices, b.packed_labels, 3, 2)
                surface["triangles"].append(ids)
                surface["labels"].append(labels)
            elif kind == "volume_vertices" and r.volume_vertices.level in (0, level + 1):
                to = volume if r.volume_vertices.level == 0 else fe
                to["positions"].append(vertex_block(r.volume_vertices, to_positions))
            elif (kind == "volume_cells" and r.volume_cells.type == pb.CELL_TYPE_TETRAHEDRON
                  and r.volume_cells.level in (0, level + 1)):
                b = r.volume_cells
                to = volume if b.level == 0 else fe
                ids, regions = element_block(b.vertices, b.regions, b.count, b.packed_vertices, b.packed_regions, 4, 1)
                to["cells"].append(ids)
                to["regions"].append(regions)
            elif kind == "summary":
                summary = r.summary
    except grpc.RpcError as e:
        sys.exit(f"\nserver {args.server}: {e.code().name}: {e.details()}")
    print(file=sys.stderr)

    def stacked(parts, width, dtype):
        return np.concatenate(parts).reshape(-1, width) if parts else np.zeros((0, width), dtype)

    points = stacked(surface["positions"], 3, np.float64)
    triangles = stacked(surface["triangles"], 3, np.int32)
    labels = stacked(surface["labels"], 2, np.int32)
    write_vtk(f"{args.out_prefix}_surface.vtk", "mmt interface mesh", points, triangles, 5, "labels", labels)
    print(f"surface: {len(points)} vertices, {len(triangles)} triangles -> {args.out_prefix}_surface.vtk")

    def write_tets(mesh, suffix, title, what):
        points = stacked(mesh["positions"], 3, np.float64)
        tets = stacked(mesh["cells"], 4, np.int32)
        regions = stacked(mesh["regions"], 1, np.int32)
        write_vtk(f"{args.out_prefix}_{suffix}.vtk", title, points, tets, 10, "region", regions)
        print(f"{what}: {len(points)} vertices, {len(tets)} tetrahedra -> {args.out_prefix}_{suffix}.vtk")

    if args.volume:
        write_tets(volume, "volume", "mmt volume mesh", "volume")
    if args.fe:
        write_tets(fe, "fe", "mmt finite-element mesh", "fe")
        for f in summary.fe:
            print(f"fe level {f.level}: {f.tetrahedra} tetrahedra in {f.seconds:.2f} s, smallest dihedral "
                  f"{f.min_dihedral_deg:.2f} deg (1st percentile {f.min_dihedral_p1_deg:.1f}, "
                  f"5th {f.min_dihedral_p5_deg:.1f})")
    if args.preview:
        with open(f"{args.out_prefix}_preview.png", "wb") as f:
            f.write(summary.preview_png)
        print(f"preview: {len(summary.preview_png)} bytes -> {args.out_prefix}_preview.png")
    print(f"server: {summary.surface_triangles} triangles, {summary.volume_cells} cells, "
          f"{summary.response_bytes} bytes sent")
    for lv in summary.levels:
        print(f"level: {lv.triangles} triangles, smallest angle {lv.min_angle_deg:.1f} deg "
              f"(1st percentile {lv.min_angle_p1_deg:.1f}, 5th {lv.min_angle_p5_deg:.1f})")


if __name__ == "__main__":
    main()
