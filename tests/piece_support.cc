#include "tests/piece_support.h"

#include <cstring>
#include <utility>
#include <vector>

#include "core/sweep/mesh_sink.h"
#include "core/sweep/piece_stitching.h"
#include "tests/test_support.h"

namespace mmt::testing {
absl::StatusOr<MeshResult> MeshPiece(const LabelVolume& volume, MeshOptions options, const SlicePiece& piece) {
  options.piece = piece;
  ExecutionContext context;
  MeshBuilder sink{GridTransform(volume.geometry())};
  absl::StatusOr<std::unique_ptr<MeshPipeline>> p =
      MeshPipeline::Create(volume.geometry(), volume.type(), options, &sink, &context);
  if (!p.ok()) return p.status();
  for (int64_t k = piece.first_slice; k < piece.end_slice; ++k) {
    if (absl::Status s = (*p)->AddSlice(SliceRef{volume.slice(k), nullptr}); !s.ok()) return s;
  }
  if (absl::Status s = (*p)->Finish(); !s.ok()) return s;
  MeshResult out;
  out.mesh_geometry = volume.geometry();
  out.surface = std::move(sink.surface());
  out.volume = std::move(sink.volume());
  return out;
}

absl::StatusOr<MeshResult> MeshInPieces(const LabelVolume& volume, const MeshOptions& options, int count) {
  const std::vector<SlicePiece> layout = SplitIntoPieces(volume.geometry().dims[2], count);
  std::vector<InterfaceMesh> surfaces;
  std::vector<VolumeMesh> volumes;
  for (const SlicePiece& piece : layout) {
    absl::StatusOr<MeshResult> m = MeshPiece(volume, options, piece);
    if (!m.ok()) return m.status();
    surfaces.push_back(std::move(m->surface));
    volumes.push_back(std::move(m->volume));
  }
  MeshResult out;
  out.mesh_geometry = volume.geometry();
  if (options.surface) {
    absl::StatusOr<InterfaceMesh> s = StitchSurfacePieces(std::move(surfaces), layout);
    if (!s.ok()) return s.status();
    out.surface = *std::move(s);
  }
  if (options.volume) {
    absl::StatusOr<VolumeMesh> v = StitchVolumePieces(std::move(volumes), layout);
    if (!v.ok()) return v.status();
    out.volume = *std::move(v);
  }
  return out;
}

std::string FirstDifference(const MeshResult& a, const MeshResult& b) {
  const InterfaceMesh &s = a.surface, &t = b.surface;
  const VolumeMesh &v = a.volume, &w = b.volume;
  const std::pair<const char*, bool> checks[] = {
      {"surface grid points", SameBytes(s.grid, t.grid)},
      {"surface positions", SameBytes(s.positions, t.positions)},
      {"surface triangles", SameBytes(s.triangles, t.triangles)},
      {"surface labels", SameBytes(s.labels, t.labels)},
      {"volume grid points", SameBytes(v.grid, w.grid)},
      {"volume positions", SameBytes(v.positions, w.positions)},
      {"tetrahedra", SameBytes(v.tets, w.tets) && SameBytes(v.tet_regions, w.tet_regions)},
      {"pyramids", SameBytes(v.pyramids, w.pyramids) && SameBytes(v.pyramid_regions, w.pyramid_regions)},
      {"prisms", SameBytes(v.prisms, w.prisms) && SameBytes(v.prism_regions, w.prism_regions)},
      {"face triangles",
       SameBytes(v.face_triangles, w.face_triangles) && SameBytes(v.face_triangle_labels, w.face_triangle_labels)},
      {"face quads", SameBytes(v.face_quads, w.face_quads) && SameBytes(v.face_quad_labels, w.face_quad_labels)},
  };
  for (const auto& [what, same] : checks) {
    if (!same) return std::string(what) + " differ";
  }
  return "";
}

}  // namespace mmt::testing
