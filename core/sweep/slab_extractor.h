// The sweep's inner loop: the pieces of one cube layer (two adjacent slices), surface and volume.
#ifndef MMT_CORE_SWEEP_SLAB_EXTRACTOR_H_
#define MMT_CORE_SWEEP_SLAB_EXTRACTOR_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid/grid_transform.h"
#include "core/grid/label_set.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"
#include "core/sweep/mesh_sink.h"
#include "core/sweep/plane_ranks.h"
#include "core/volume_mesh.h"

namespace mmt {

namespace cube {
class CubeTable;
class TableEntry;
struct PieceRange;
}  // namespace cube
struct SlabCodeSlots;

// What a sweep produces.
struct ExtractOptions {
  bool surface = true;
  bool volume = false;
  bool pure_tets = false;  // volume in tetrahedra only
  LabelSet excluded;       // labels left out of the volume (not of the surface)
};

// A cube the surface sweep visits (mixed, or on the box), as the counting pass found it.
struct CubeVisit {
  int32_t i, j;
  uint16_t entry;     // CubeTable entry index
  uint8_t box_faces;  // bit f: cube face f lies on the box
};

// What a slab contributes to one output, known before extracting it.
struct SlabCounts {
  int64_t owned = 0, top = 0;  // vertices (see SlabVertices)
  int64_t triangles = 0;       // surface
  int64_t tets = 0, pyramids = 0, prisms = 0, face_triangles = 0, face_quads = 0;  // volume
  friend bool operator==(const SlabCounts&, const SlabCounts&) = default;
};

// Where the in-memory driver writes one output's vertices: straight into the final arrays under
// their global ids, plane vertices numbered by rank among the keys the counting pass found.
struct VertexTarget {
  GridPoint* grid = nullptr;  // the whole mesh's arrays, by global vertex id
  Vec3* positions = nullptr;
  const GridTransform* transform = nullptr;
  int64_t first_vertex = 0;   // global id of the slab's first owned vertex
  int64_t top_first = 0;      // global id of the slab's first top-plane vertex
  int64_t bottom_first = 0;   // global id of the slab below's first top-plane vertex
  const PlaneRanks* top = nullptr;     // keys of this slab's top plane
  const PlaneRanks* bottom = nullptr;  // keys of the slab below's top plane (k > 0)
  // Made so far; `missing_plane_keys` counts plane vertices whose key the counting pass did not
  // find (a bug: the caller fails with an internal error).
  int64_t owned = 0, top_made = 0, bottom_used = 0, missing_plane_keys = 0;
};

// Surface pieces written in place: at the slab's first triangle.
struct SurfaceTarget {
  VertexTarget vertices;
  Triangle* triangles = nullptr;
  LabelPair* labels = nullptr;
  int64_t triangle_count = 0;
};

// Volume pieces written in place: each array at the slab's first piece of its kind.
struct VolumeTarget {
  VertexTarget vertices;
  Tetrahedron* tets = nullptr;
  int32_t* tet_regions = nullptr;
  Pyramid* pyramids = nullptr;
  int32_t* pyramid_regions = nullptr;
  Prism* prisms = nullptr;
  int32_t* prism_regions = nullptr;
  Triangle* face_triangles = nullptr;
  LabelPair* face_triangle_labels = nullptr;
  Quad* face_quads = nullptr;
  LabelPair* face_quad_labels = nullptr;
  SlabCounts made;  // pieces written so far (vertex counts are in `vertices`)
};

// Per-thread scratch for the slabs of one volume. Not thread-safe; cheap to reuse.
class SlabExtractor {
 public:
  // `flip`: the direction matrix reverses orientation; pieces are emitted mirrored in index
  // space so that they are positively oriented in physical space.
  SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip,
                const ExtractOptions& options);

  // Streaming: fills the chunks asked for (non-null; not finalised) with the pieces of cube
  // layer k. `lower` and `upper` hold slices k and k+1: dims[0] * dims[1] labels of the
  // extractor's type, x fastest.
  void Extract(const uint8_t* lower, const uint8_t* upper, int64_t k, SurfaceChunk* surface,
               VolumeChunk* volume);

  // Counting pass: what Extract would produce for slab k, each vertex counted by the cube
  // responsible for its grid column. Optionally records the top-plane keys, and (surface
  // only) the cubes visited.
  void Count(const uint8_t* lower, const uint8_t* upper, int64_t k, SlabCounts* surface,
             SlabCounts* volume, std::vector<CubeVisit>* visits,
             std::vector<uint32_t>* surface_top_keys, std::vector<uint32_t>* volume_top_keys);

  // In-memory pass 2: writes slab k's pieces in place, in Extract's order and numbering.
  // Surface only, from the cubes Count recorded:
  void ExtractRecorded(const uint8_t* lower, const uint8_t* upper, int64_t k,
                       const std::vector<CubeVisit>& visits, SurfaceTarget* surface);
  // Any outputs (null when not wanted), sweeping again:
  void ExtractInPlace(const uint8_t* lower, const uint8_t* upper, int64_t k, SurfaceTarget* surface,
                      VolumeTarget* volume);

  // Plane keys are below this (SlabVertices::Finalize's argument).
  size_t plane_keys() const;

  // Slab k's bottom vertices into v->open_bottom, in key order, for a slab with an open bottom
  // (see SlabVertices); `v` finalised.
  void ListOpenBottom(int64_t k, SlabVertices* v) const;

 private:
  // Vertex references at the shared positions of two rows of grid columns (the rows j and j+1
  // of the cube row being swept), entry (column * slots + slot), for one output's numbering.
  // An entry is (generation << 32 | reference); it is valid when its generation is the row's,
  // so rows never need clearing.
  struct VertexSlots {
    std::array<std::vector<uint64_t>, 2> rows;
    std::array<uint64_t, 2> generation = {0, 0};
    std::array<int32_t, 101> refs{};  // per code, for the cube being emitted
  };

  template <typename T, typename Visit>
  void Sweep(const T* lower, const T* upper, int64_t k, bool uniform_cubes, Visit&& visit);
  template <typename Visit>
  void Dispatch(const uint8_t* lower, const uint8_t* upper, int64_t k, bool uniform_cubes,
                Visit&& visit);
  template <typename T>
  void Replay(const T* lower, const T* upper, int64_t k, const std::vector<CubeVisit>& visits,
              SurfaceTarget* target);
  void StartSlab(int64_t k);
  void NextRow();

  template <typename VOut>
  int32_t Resolve(VertexSlots& slots, int code, int64_t i, VOut& vout);
  template <typename VOut, typename TOut>
  void EmitSurface(int64_t i, int box_faces, const cube::TableEntry& e, const int32_t* reps,
                   VOut& vout, TOut& tout);
  template <typename VOut, typename COut>
  void EmitVolume(int64_t i, int box_faces, const cube::TableEntry& e, const int32_t* reps,
                  VOut& vout, COut& cout);
  // Bit c set when class c's label is excluded from the volume.
  uint32_t ExcludedClasses(const cube::TableEntry& e, const int32_t* reps) const;

  void CountSurface(int64_t i, const cube::TableEntry& e, int box_faces, SlabCounts* counts,
                    std::vector<uint32_t>* top_keys) const;
  void CountVolume(int64_t i, const cube::TableEntry& e, int box_faces, const int32_t* reps,
                   SlabCounts* counts, std::vector<uint32_t>* top_keys) const;

  std::array<int64_t, 3> dims_;
  LabelType type_;
  bool flip_;
  ExtractOptions options_;
  const cube::CubeTable* table_;
  const SlabCodeSlots* slots_;
  std::array<uint64_t, 2> row_generation_ = {0, 0};
  uint64_t next_generation_ = 1;
  VertexSlots surface_slots_, volume_slots_;
  std::vector<uint8_t> mixed_;
  // Current slab and cube row.
  int64_t j_ = 0, k_ = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_SLAB_EXTRACTOR_H_
