#include "core/interface_extraction.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <memory>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/grid_transform.h"
#include "core/mesh_sink.h"
#include "core/plane_ranks.h"
#include "core/slab_extractor.h"
#include "core/status_macros.h"
#include "core/thread_pool.h"

namespace mmt {
namespace {

// Whether a slice holds kOutsideLabel (only signed label types can).
bool HoldsOutsideLabel(const uint8_t* slice, LabelType type, int64_t n) {
  if (type == LabelType::kInt16) {
    const int16_t* p = reinterpret_cast<const int16_t*>(slice);
    return std::find(p, p + n, static_cast<int16_t>(kOutsideLabel)) != p + n;
  }
  if (type == LabelType::kInt32) {
    const int32_t* p = reinterpret_cast<const int32_t*>(slice);
    return std::find(p, p + n, kOutsideLabel) != p + n;
  }
  return false;
}

// Touches fresh output memory in bulk and in parallel (MADV_POPULATE_WRITE is ~1.5x cheaper
// than first-touch faults and runs on every thread); a no-op where the kernel lacks it.
void PrefaultInParallel(int threads, const std::vector<std::pair<void*, size_t>>& regions) {
#ifdef MADV_POPULATE_WRITE
  constexpr size_t kBlock = size_t{8} << 20;
  std::vector<std::pair<char*, size_t>> blocks;
  const uintptr_t page = static_cast<uintptr_t>(sysconf(_SC_PAGESIZE));
  for (const auto& [data, bytes] : regions) {
    // Only whole pages inside the region (the allocator maps large arrays page-aligned).
    const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + page - 1) & ~(page - 1);
    const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(page - 1);
    for (uintptr_t b = begin; b < end; b += kBlock) {
      blocks.push_back({reinterpret_cast<char*>(b), std::min<uintptr_t>(kBlock, end - b)});
    }
  }
  ParallelFor(threads, static_cast<int64_t>(blocks.size()), [&](int, int64_t i) {
    madvise(blocks[i].first, blocks[i].second, MADV_POPULATE_WRITE);  // advisory
    return absl::OkStatus();
  }).IgnoreError();
#endif
}

}  // namespace

absl::StatusOr<InterfaceMesh> ExtractInterfaceMesh(const LabelVolume& volume, int threads,
                                                   const ExecutionContext& context) {
  const VolumeGeometry& g = volume.geometry();
  MMT_RETURN_IF_ERROR(ValidateGeometry(g));
  const int64_t slabs = g.dims[2] - 1;
  const GridTransform transform(g);
  std::vector<std::unique_ptr<SlabExtractor>> extractors(threads);
  auto extractor = [&](int worker) -> SlabExtractor& {
    if (extractors[worker] == nullptr) {
      extractors[worker] = std::make_unique<SlabExtractor>(g.dims, volume.type(), transform.flips());
    }
    return *extractors[worker];
  };
  // Progress: the counting pass is the first quarter of the work. Reported by the caller's
  // thread (worker 0) only.
  std::atomic<int64_t> done{0};
  auto progress = [&](int worker, double from, double to) {
    const int64_t d = ++done;
    if (worker == 0) context.ReportProgress("extract", from + (to - from) * d / slabs);
  };

  // Pass 1: counts and the cubes to visit, and the reserved label.
  std::vector<SlabCounts> counts(slabs);
  std::vector<std::vector<CubeVisit>> visits(slabs);
  std::vector<std::vector<uint32_t>> top_keys(slabs);
  MMT_RETURN_IF_ERROR(ParallelFor(threads, slabs, [&](int worker, int64_t k) -> absl::Status {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    const uint8_t *lower = volume.slice(k), *upper = volume.slice(k + 1);
    if (HoldsOutsideLabel(lower, volume.type(), g.slice_voxels()) ||
        (k == slabs - 1 && HoldsOutsideLabel(upper, volume.type(), g.slice_voxels()))) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "label %d is reserved for the outside of the volume (found in slice %d or %d)",
          kOutsideLabel, k, k + 1));
    }
    counts[k] = extractor(worker).CountSurface(lower, upper, k, &visits[k], &top_keys[k]);
    progress(worker, 0.0, 0.25);
    return absl::OkStatus();
  }));

  // Every slab's place in the output.
  std::vector<int64_t> first_vertex(slabs + 1, 0), first_triangle(slabs + 1, 0);
  for (int64_t k = 0; k < slabs; ++k) {
    first_vertex[k + 1] = first_vertex[k] + counts[k].owned + counts[k].top;
    first_triangle[k + 1] = first_triangle[k] + counts[k].triangles;
  }
  if (first_vertex[slabs] > std::numeric_limits<int32_t>::max()) {
    return absl::ResourceExhaustedError("surface has more than 2^31 - 1 vertices");
  }
  InterfaceMesh mesh;
  mesh.grid.resize(first_vertex[slabs]);
  mesh.positions.resize(first_vertex[slabs]);
  mesh.triangles.resize(first_triangle[slabs]);
  mesh.labels.resize(first_triangle[slabs]);
  PrefaultInParallel(threads, {{mesh.grid.data(), mesh.grid.size() * sizeof(GridPoint)},
                               {mesh.positions.data(), mesh.positions.size() * sizeof(Vec3)},
                               {mesh.triangles.data(), mesh.triangles.size() * sizeof(Triangle)},
                               {mesh.labels.data(), mesh.labels.size() * sizeof(LabelPair)}});

  // Pass 2: emit each slab's recorded cubes straight into place, its plane vertices numbered
  // by rank among the keys the counting pass found.
  done = 0;
  struct Scratch {
    PlaneRanks top, bottom;
  };
  std::vector<std::unique_ptr<Scratch>> scratch(threads);
  const size_t plane_keys = extractor(0).plane_keys();
  MMT_RETURN_IF_ERROR(ParallelFor(threads, slabs, [&](int worker, int64_t k) -> absl::Status {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    if (scratch[worker] == nullptr) scratch[worker] = std::make_unique<Scratch>();
    Scratch& s = *scratch[worker];
    s.top.Build(top_keys[k], plane_keys);
    if (k > 0) s.bottom.Build(top_keys[k - 1], plane_keys);
    SlabTarget target;
    target.grid = mesh.grid.data();
    target.positions = mesh.positions.data();
    target.transform = &transform;
    target.first_vertex = first_vertex[k];
    target.top_first = first_vertex[k] + counts[k].owned;
    target.bottom_first = k > 0 ? first_vertex[k - 1] + counts[k - 1].owned : 0;
    target.top = &s.top;
    target.bottom = &s.bottom;
    target.triangles = mesh.triangles.data() + first_triangle[k];
    target.labels = mesh.labels.data() + first_triangle[k];
    extractor(worker).ExtractRecorded(volume.slice(k), volume.slice(k + 1), k, visits[k], &target);
    std::vector<CubeVisit>().swap(visits[k]);  // done with it
    const SlabCounts made{target.owned, target.top_made, target.triangle_count};
    const int64_t bottom_expected = k > 0 ? counts[k - 1].top : 0;
    if (!(made == counts[k]) || target.missing_plane_keys != 0 ||
        target.bottom_used != bottom_expected || s.top.size() != static_cast<size_t>(counts[k].top)) {
      return absl::InternalError(absl::StrFormat(
          "slab %d made %d/%d/%d vertices/top-plane vertices/triangles and used %d bottom-plane "
          "vertices (%d unknown), counted %d/%d/%d and %d: the slabs do not stitch",
          k, made.owned, made.top, made.triangles, target.bottom_used, target.missing_plane_keys,
          counts[k].owned, counts[k].top, counts[k].triangles, bottom_expected));
    }
    progress(worker, 0.25, 1.0);
    return absl::OkStatus();
  }));
  return mesh;
}

}  // namespace mmt
