#!/usr/bin/python3
"""Meshes a NIfTI label volume on an mmt-server: a short, complete client in Python.

Usage: mesh_client.py HOST:PORT INPUT.nii[.gz] OUT_PREFIX [--volume] [--smooth N]
                      [--simplify F | --target-triangles N] [--proto-dir DIR]

Writes OUT_PREFIX_surface.vtk (the interface mesh: one triangle per interface piece, cell
data "labels" with the two regions it separates) and, with --volume, OUT_PREFIX_volume.vtk
(tetrahedra, cell data "region"). Prints the server's summary.

Needs Debian's python3-grpcio, python3-grpc-tools (stubs are compiled from the .proto at
start-up) and python3-nibabel (to read NIfTI).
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


def requests(pb, data, dims, spacing, origin, direction, options):
    label_type = {np.dtype(np.uint8): pb.LABEL_TYPE_UINT8, np.dtype(np.uint16): pb.LABEL_TYPE_UINT16,
                  np.dtype(np.int16): pb.LABEL_TYPE_INT16, np.dtype(np.int32): pb.LABEL_TYPE_INT32}
    header = pb.VolumeHeader(dims=dims, spacing=spacing, origin=origin, direction=direction,
                             label_type=label_type[data.dtype], codec=pb.CODEC_DEFLATE,
                             options=options)
    yield pb.MeshRequest(header=header)
    little = data.astype(data.dtype.newbyteorder("<"), copy=False)
    per_slab = max(1, (4 << 20) // (dims[0] * dims[1] * data.dtype.itemsize))
    for k in range(0, dims[2], per_slab):
        n = min(per_slab, dims[2] - k)
        raw = little[:, :, k:k + n].tobytes(order="F")  # x fastest, then y, then z
        yield pb.MeshRequest(slab=pb.Slab(first_slice=k, slice_count=n, data=zlib.compress(raw, 6)))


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
    parser.add_argument("--smooth", type=int, default=0, help="Taubin smoothing iterations")
    parser.add_argument("--simplify", type=float, default=0, help="fraction of triangles to keep")
    parser.add_argument("--target-triangles", type=int, default=0,
                        help="number of triangles to keep (instead of --simplify)")
    parser.add_argument("--proto-dir", default=os.path.join(HERE, "..", "..", "proto"))
    args = parser.parse_args()

    pb, rpc = load_stubs(os.path.abspath(args.proto_dir))
    data, dims, spacing, origin, direction = read_nifti(args.input)
    options = pb.MeshOptions(surface=True, volume=args.volume, pure_tets=args.volume,
                             smoothing=pb.Smoothing(iterations=args.smooth))
    if args.simplify and args.target_triangles:
        parser.error("--simplify and --target-triangles: one level, one of them")
    if args.simplify:
        options.simplification.fractions.append(args.simplify)
    if args.target_triangles:
        options.simplification.target_triangles.append(args.target_triangles)

    # Blocks arrive in id order; level 1 is the simplified surface when one was asked for.
    surface = {"positions": [], "triangles": [], "labels": []}
    volume = {"positions": [], "cells": [], "regions": []}
    level = 1 if args.simplify or args.target_triangles else 0
    channel = grpc.insecure_channel(args.server, options=[("grpc.max_receive_message_length", 64 << 20)])
    stub = rpc.MeshServiceStub(channel)
    summary = None
    try:
        for r in stub.Mesh(requests(pb, data, dims, spacing, origin, direction, options)):
            kind = r.WhichOneof("kind")
            if kind == "progress":
                print(f"\r{r.progress.phase:9s} {100 * r.progress.fraction:5.1f} %", end="", file=sys.stderr)
            elif kind == "surface_vertices" and r.surface_vertices.level == level:
                surface["positions"].append(np.frombuffer(r.surface_vertices.positions, "<f8"))
            elif kind == "surface_triangles" and r.surface_triangles.level == level:
                surface["triangles"].append(np.frombuffer(r.surface_triangles.vertices, "<i4"))
                surface["labels"].append(np.frombuffer(r.surface_triangles.labels, "<i4"))
            elif kind == "volume_vertices":
                volume["positions"].append(np.frombuffer(r.volume_vertices.positions, "<f8"))
            elif kind == "volume_cells" and r.volume_cells.type == pb.CELL_TYPE_TETRAHEDRON:
                volume["cells"].append(np.frombuffer(r.volume_cells.vertices, "<i4"))
                volume["regions"].append(np.frombuffer(r.volume_cells.regions, "<i4"))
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
    if args.volume:
        vpoints = stacked(volume["positions"], 3, np.float64)
        tets = stacked(volume["cells"], 4, np.int32)
        regions = stacked(volume["regions"], 1, np.int32)
        write_vtk(f"{args.out_prefix}_volume.vtk", "mmt volume mesh", vpoints, tets, 10, "region", regions)
        print(f"volume: {len(vpoints)} vertices, {len(tets)} tetrahedra -> {args.out_prefix}_volume.vtk")
    print(f"server: {summary.surface_triangles} triangles, {summary.volume_cells} cells, "
          f"{summary.response_bytes} bytes sent")
    for lv in summary.levels:
        print(f"level: {lv.triangles} triangles, smallest angle {lv.min_angle_deg:.1f} deg "
              f"(1st percentile {lv.min_angle_p1_deg:.1f}, 5th {lv.min_angle_p5_deg:.1f})")


if __name__ == "__main__":
    main()
