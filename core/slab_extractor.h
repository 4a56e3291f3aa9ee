// The sweep's inner loop: the interface pieces of one cube layer (two adjacent slices).
#ifndef MMT_CORE_SLAB_EXTRACTOR_H_
#define MMT_CORE_SLAB_EXTRACTOR_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid_transform.h"
#include "core/interface_mesh.h"
#include "core/label_volume.h"
#include "core/mesh_sink.h"
#include "core/plane_ranks.h"

namespace mmt {

namespace cube {
class CubeTable;
class TableEntry;
struct PieceRange;
}  // namespace cube
struct SlabCodeSlots;

// A cube the sweep visits (mixed, or on the box), as the counting pass found it.
struct CubeVisit {
  int32_t i, j;
  uint16_t entry;     // CubeTable entry index
  uint8_t box_faces;  // bit f: cube face f lies on the box
};

// Where ExtractRecorded writes a slab: every vertex and triangle straight into the mesh's final
// arrays under its global id, the plane vertices numbered by rank (see SurfaceChunk).
struct SlabTarget {
  GridPoint* grid = nullptr;       // the whole mesh's arrays, by global vertex id
  Vec3* positions = nullptr;
  const GridTransform* transform = nullptr;
  int64_t first_vertex = 0;        // global id of the slab's first owned vertex
  int64_t top_first = 0;           // global id of the slab's first top-plane vertex
  int64_t bottom_first = 0;        // global id of the slab below's first top-plane vertex
  const PlaneRanks* top = nullptr;     // keys of this slab's top plane (from the counting pass)
  const PlaneRanks* bottom = nullptr;  // keys of the slab below's top plane (k > 0)
  Triangle* triangles = nullptr;   // at the slab's first triangle
  LabelPair* labels = nullptr;
  // Made so far; `missing_plane_keys` counts plane vertices whose key the counting pass did
  // not find (a bug: the caller fails with an internal error).
  int64_t owned = 0, top_made = 0, bottom_used = 0, triangle_count = 0, missing_plane_keys = 0;
};

// What a slab contributes to the mesh, known before extracting it (see SurfaceChunk).
struct SlabCounts {
  int64_t owned = 0;
  int64_t top = 0;
  int64_t triangles = 0;
  friend bool operator==(const SlabCounts&, const SlabCounts&) = default;
};

// Per-thread scratch for the slabs of one volume. Not thread-safe; cheap to reuse.
class SlabExtractor {
 public:
  // `flip`: emit triangles clockwise in index space (for direction matrices that reverse
  // orientation, so that they are counter-clockwise in physical space).
  SlabExtractor(const std::array<int64_t, 3>& dims, LabelType type, bool flip);

  // Fills `out` (owned, top, bottom_keys, triangles, labels; not finalised) with the interfaces
  // inside cube layer k and the box faces it touches. `lower` and `upper` hold slices k and
  // k+1: dims[0] * dims[1] labels of the extractor's type, x fastest.
  void ExtractSurface(const uint8_t* lower, const uint8_t* upper, int64_t k, SurfaceChunk* out);

  // The counts ExtractSurface will produce for the same slab, at a fraction of its cost: each
  // vertex is counted by the cube responsible for its grid column. Appends the cubes visited to
  // `visits` when given.
  SlabCounts CountSurface(const uint8_t* lower, const uint8_t* upper, int64_t k,
                          std::vector<CubeVisit>* visits = nullptr,
                          std::vector<uint32_t>* top_keys = nullptr);

  // Emits the cubes `visits` recorded for slab k, in the same order and with the same
  // vertex creation order as ExtractSurface, into `target`.
  void ExtractRecorded(const uint8_t* lower, const uint8_t* upper, int64_t k,
                       const std::vector<CubeVisit>& visits, SlabTarget* target);

  // Plane keys are below this (SurfaceChunk::Finalize's argument).
  size_t plane_keys() const;

 private:
  template <typename T, typename Visit>
  void Sweep(const T* lower, const T* upper, int64_t k, Visit&& visit);
  template <typename Visit>
  void Dispatch(const uint8_t* lower, const uint8_t* upper, int64_t k, Visit&& visit);
  template <typename Out>
  void Emit(int64_t i, const cube::TableEntry& e, const cube::PieceRange& pieces,
            const int32_t* reps, Out& out);
  template <typename Out>
  void EmitCube(int64_t i, int box_faces, const cube::TableEntry& e, const int32_t* reps, Out& out);
  template <typename T>
  void Replay(const T* lower, const T* upper, int64_t k, const std::vector<CubeVisit>& visits,
              SlabTarget* target);
  void StartSlab(int64_t k);
  void NextRow();
  void Count(int64_t i, const cube::TableEntry& e, int box_faces, SlabCounts* counts,
             std::vector<uint32_t>* top_keys) const;

  std::array<int64_t, 3> dims_;
  LabelType type_;
  bool flip_;
  const cube::CubeTable* table_;
  const SlabCodeSlots* slots_;
  // Vertex references at the shared positions of two rows of grid columns (the rows j and j+1
  // of the cube row being swept), entry (column * slots + slot). An entry is
  // (generation << 32 | reference); it is valid when its generation is the row's, so rows
  // never need clearing.
  std::array<std::vector<uint64_t>, 2> row_slots_;
  std::array<uint64_t, 2> row_generation_ = {0, 0};
  uint64_t next_generation_ = 1;
  std::vector<uint8_t> mixed_;
  std::array<int32_t, 101> code_refs_{};
  // Current slab and cube row.
  int64_t j_ = 0, k_ = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_SLAB_EXTRACTOR_H_
