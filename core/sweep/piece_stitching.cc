#include "core/sweep/piece_stitching.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

#include "absl/strings/str_format.h"

namespace mmt {
namespace {

// Checks piece `p` of `layout` against its layout and the piece below (null for the first);
// sets `*shared` to the number of vertices it starts with that the piece below ends with.
template <typename Mesh>
absl::Status CheckPiece(const Mesh& mesh, const Mesh* below, const std::vector<SlicePiece>& layout,
                        size_t p, size_t* shared) {
  const SlicePiece& piece = layout[p];
  if (mesh.grid.size() != mesh.positions.size()) {
    return absl::DataLossError(absl::StrFormat(
        "piece %d (slices %d to %d) has %d vertices but %d grid points", p, piece.first_slice,
        piece.end_slice - 1, mesh.positions.size(), mesh.grid.size()));
  }
  const int64_t z0 = 12 * piece.first_slice, z1 = 12 * (piece.end_slice - 1);
  for (const GridPoint& g : mesh.grid) {
    if (g.z < z0 || g.z > z1) {
      return absl::DataLossError(absl::StrFormat(
          "piece %d (slices %d to %d) has a vertex at z = %g voxels, outside it", p,
          piece.first_slice, piece.end_slice - 1, g.z / 12.0));
    }
  }
  *shared = 0;
  if (below == nullptr) return absl::OkStatus();
  if (layout[p - 1].end_slice != piece.first_slice + 1) {
    return absl::DataLossError(absl::StrFormat("pieces %d and %d do not share one slice", p - 1, p));
  }
  auto on_plane = [z0](const GridPoint& g) { return g.z == z0; };
  const size_t bottom = static_cast<size_t>(
      std::find_if_not(mesh.grid.begin(), mesh.grid.end(), on_plane) - mesh.grid.begin());
  const size_t top = static_cast<size_t>(
      std::find_if_not(below->grid.rbegin(), below->grid.rend(), on_plane) - below->grid.rbegin());
  const size_t at = below->grid.size() - top;
  if (bottom != top ||
      (bottom > 0 && (std::memcmp(&mesh.grid[0], &below->grid[at], bottom * sizeof(GridPoint)) != 0 ||
                      std::memcmp(&mesh.positions[0], &below->positions[at], bottom * sizeof(Vec3)) != 0))) {
    return absl::DataLossError(absl::StrFormat(
        "pieces %d and %d disagree on their shared slice %d (%d and %d vertices on it, or other "
        "ones)",
        p - 1, p, piece.first_slice, top, bottom));
  }
  *shared = bottom;
  return absl::OkStatus();
}

// Appends `from`'s elements to `to`, each vertex id plus `shift`.
template <size_t N>
void AppendShifted(const Buffer<std::array<int32_t, N>>& from, int64_t shift,
                   Buffer<std::array<int32_t, N>>* to) {
  const size_t at = to->size();
  to->resize(at + from.size());
  for (size_t e = 0; e < from.size(); ++e) {
    for (size_t i = 0; i < N; ++i) (*to)[at + e][i] = static_cast<int32_t>(from[e][i] + shift);
  }
}

template <typename T>
void AppendFrom(const Buffer<T>& from, size_t first, Buffer<T>* to) {
  to->insert(to->end(), from.begin() + static_cast<std::ptrdiff_t>(first), from.end());
}

// The stitched mesh's vertices and, through `each`, its elements: `each(piece, shift, out)`.
template <typename Mesh, typename Elements>
absl::StatusOr<Mesh> Stitch(std::vector<Mesh> pieces, const std::vector<SlicePiece>& layout,
                            Elements&& each) {
  if (pieces.size() != layout.size() || pieces.empty()) {
    return absl::DataLossError(
        absl::StrFormat("%d meshes for %d pieces", pieces.size(), layout.size()));
  }
  std::vector<size_t> shared(pieces.size());
  int64_t vertices = 0;
  for (size_t p = 0; p < pieces.size(); ++p) {
    if (absl::Status s = CheckPiece(pieces[p], p == 0 ? nullptr : &pieces[p - 1], layout, p, &shared[p]);
        !s.ok()) {
      return s;
    }
    vertices += static_cast<int64_t>(pieces[p].positions.size() - shared[p]);
  }
  if (vertices > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("mesh has more than 2^31 - 1 vertices");
  }
  Mesh out;
  out.grid.reserve(static_cast<size_t>(vertices));
  out.positions.reserve(static_cast<size_t>(vertices));
  for (size_t p = 0; p < pieces.size(); ++p) {
    // Piece vertex n is stitched vertex (vertices so far) - shared + n: the first `shared` are
    // the piece below's last.
    const int64_t shift = static_cast<int64_t>(out.positions.size()) - static_cast<int64_t>(shared[p]);
    AppendFrom(pieces[p].grid, shared[p], &out.grid);
    AppendFrom(pieces[p].positions, shared[p], &out.positions);
    each(pieces[p], shift, &out);
    if (p > 0) pieces[p - 1] = Mesh();  // its top slice was needed until now
  }
  return out;
}

}  // namespace

std::vector<SlicePiece> SplitIntoPieces(int64_t slices, int count) {
  const int64_t layers = slices - 1;
  const int64_t n = std::clamp<int64_t>(count, 1, std::max<int64_t>(1, layers));
  std::vector<SlicePiece> pieces;
  int64_t first = 0;
  for (int64_t p = 0; p < n; ++p) {
    const int64_t end_layer = layers * (p + 1) / n;  // exclusive
    pieces.push_back({first, end_layer + 1});
    first = end_layer;
  }
  return pieces;
}

absl::StatusOr<InterfaceMesh> StitchSurfacePieces(std::vector<InterfaceMesh> pieces,
                                                  const std::vector<SlicePiece>& layout) {
  return Stitch(std::move(pieces), layout, [](const InterfaceMesh& piece, int64_t shift, InterfaceMesh* out) {
    AppendShifted(piece.triangles, shift, &out->triangles);
    AppendFrom(piece.labels, 0, &out->labels);
  });
}

absl::StatusOr<VolumeMesh> StitchVolumePieces(std::vector<VolumeMesh> pieces,
                                              const std::vector<SlicePiece>& layout) {
  return Stitch(std::move(pieces), layout, [](const VolumeMesh& piece, int64_t shift, VolumeMesh* out) {
    AppendShifted(piece.tets, shift, &out->tets);
    AppendFrom(piece.tet_regions, 0, &out->tet_regions);
    AppendShifted(piece.pyramids, shift, &out->pyramids);
    AppendFrom(piece.pyramid_regions, 0, &out->pyramid_regions);
    AppendShifted(piece.prisms, shift, &out->prisms);
    AppendFrom(piece.prism_regions, 0, &out->prism_regions);
    AppendShifted(piece.face_triangles, shift, &out->face_triangles);
    AppendFrom(piece.face_triangle_labels, 0, &out->face_triangle_labels);
    AppendShifted(piece.face_quads, shift, &out->face_quads);
    AppendFrom(piece.face_quad_labels, 0, &out->face_quad_labels);
  });
}

}  // namespace mmt
