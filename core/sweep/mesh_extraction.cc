#include "core/sweep/mesh_extraction.h"

#include <algorithm>
#include <atomic>
#include <limits>
#include <memory>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/grid/grid_transform.h"
#include "core/prefault.h"
#include "core/status_macros.h"
#include "core/sweep/plane_ranks.h"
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

// One output's per-slab places: prefix sums of the counts.
struct Layout {
  std::vector<SlabCounts> counts;  // per slab
  std::vector<SlabCounts> first;   // per slab: the totals of the slabs before it
  SlabCounts total;

  explicit Layout(int64_t slabs) : counts(slabs), first(slabs) {}
  absl::Status Sum() {
    for (size_t k = 0; k < counts.size(); ++k) {
      first[k] = total;
      const SlabCounts& c = counts[k];
      total.owned += c.owned + c.top;  // all vertices, in `owned`
      total.triangles += c.triangles;
      total.tets += c.tets;
      total.pyramids += c.pyramids;
      total.prisms += c.prisms;
      total.face_triangles += c.face_triangles;
      total.face_quads += c.face_quads;
    }
    if (total.owned > std::numeric_limits<int32_t>::max()) {
      return absl::ResourceExhaustedError("mesh has more than 2^31 - 1 vertices");
    }
    return absl::OkStatus();
  }
  // Vertex part of slab k's target.
  VertexTarget Vertices(int64_t k, Buffer<GridPoint>& grid, Buffer<Vec3>& positions,
                        const GridTransform& transform, const PlaneRanks& top,
                        const PlaneRanks& bottom) const {
    VertexTarget v;
    v.grid = grid.data();
    v.positions = positions.data();
    v.transform = &transform;
    v.first_vertex = first[k].owned;
    v.top_first = first[k].owned + counts[k].owned;
    v.bottom_first = k > 0 ? first[k - 1].owned + counts[k - 1].owned : 0;
    v.top = &top;
    v.bottom = &bottom;
    return v;
  }
  // OK when slab k made what was counted.
  absl::Status Check(int64_t k, const VertexTarget& v, SlabCounts made, const char* what) const {
    made.owned = v.owned;
    made.top = v.top_made;
    const int64_t bottom_expected = k > 0 ? counts[k - 1].top : 0;
    if (!(made == counts[k]) || v.missing_plane_keys != 0 || v.bottom_used != bottom_expected) {
      return absl::InternalError(absl::StrFormat(
          "%s slab %d made %d/%d vertices (owned/top plane) and %d/%d/%d/%d/%d/%d pieces, used "
          "%d bottom-plane vertices (%d unknown); counted %d/%d, %d/%d/%d/%d/%d/%d and %d: the "
          "slabs do not stitch",
          what, k, made.owned, made.top, made.triangles, made.tets, made.pyramids, made.prisms,
          made.face_triangles, made.face_quads, v.bottom_used, v.missing_plane_keys,
          counts[k].owned, counts[k].top, counts[k].triangles, counts[k].tets,
          counts[k].pyramids, counts[k].prisms, counts[k].face_triangles, counts[k].face_quads,
          bottom_expected));
    }
    return absl::OkStatus();
  }
};

}  // namespace

absl::StatusOr<ExtractedMeshes> ExtractMeshes(const LabelVolume& volume,
                                              const ExtractOptions& options, int threads,
                                              const ExecutionContext& context) {
  const VolumeGeometry& g = volume.geometry();
  MMT_RETURN_IF_ERROR(ValidateGeometry(g));
  const int64_t slabs = g.dims[2] - 1;
  const GridTransform transform(g);
  const bool surface = options.surface, vol = options.volume;
  // Surface alone: the counting pass records the cubes it visits and the second pass replays
  // them; with the volume (which visits nearly every cube) the second pass sweeps again.
  const bool replay = surface && !vol;
  std::vector<std::unique_ptr<SlabExtractor>> extractors(threads);
  auto extractor = [&](int worker) -> SlabExtractor& {
    if (extractors[worker] == nullptr) {
      extractors[worker] =
          std::make_unique<SlabExtractor>(g.dims, volume.type(), transform.flips(), options);
    }
    return *extractors[worker];
  };
  // Progress: the counting pass is the first quarter of the work, reported by the caller's
  // thread (worker 0) only.
  std::atomic<int64_t> done{0};
  auto progress = [&](int worker, double from, double to) {
    const int64_t d = ++done;
    if (worker == 0) context.ReportProgress("extract", from + (to - from) * d / slabs);
  };

  // Pass 1: counts, plane keys, visited cubes; and the reserved label.
  Layout surface_layout(slabs), volume_layout(slabs);
  std::vector<std::vector<CubeVisit>> visits(replay ? slabs : 0);
  std::vector<std::vector<uint32_t>> surface_keys(surface ? slabs : 0), volume_keys(vol ? slabs : 0);
  MMT_RETURN_IF_ERROR(ParallelFor(threads, slabs, [&](int worker, int64_t k) -> absl::Status {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    const uint8_t *lower = volume.slice(k), *upper = volume.slice(k + 1);
    if (HoldsOutsideLabel(lower, volume.type(), g.slice_voxels()) ||
        (k == slabs - 1 && HoldsOutsideLabel(upper, volume.type(), g.slice_voxels()))) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "label %d is reserved for the outside of the volume (found in slice %d or %d)",
          kOutsideLabel, k, k + 1));
    }
    extractor(worker).Count(lower, upper, k, surface ? &surface_layout.counts[k] : nullptr,
                            vol ? &volume_layout.counts[k] : nullptr,
                            replay ? &visits[k] : nullptr, surface ? &surface_keys[k] : nullptr,
                            vol ? &volume_keys[k] : nullptr);
    progress(worker, 0.0, 0.25);
    return absl::OkStatus();
  }));
  MMT_RETURN_IF_ERROR(surface_layout.Sum());
  MMT_RETURN_IF_ERROR(volume_layout.Sum());

  ExtractedMeshes out;
  InterfaceMesh& mesh = out.surface;
  VolumeMesh& vm = out.volume;
  std::vector<std::pair<void*, size_t>> fresh;
  if (surface) {
    const SlabCounts& t = surface_layout.total;
    mesh.grid.resize(t.owned);
    mesh.positions.resize(t.owned);
    mesh.triangles.resize(t.triangles);
    mesh.labels.resize(t.triangles);
    fresh.insert(fresh.end(), {Region(mesh.grid), Region(mesh.positions), Region(mesh.triangles),
                               Region(mesh.labels)});
  }
  if (vol) {
    const SlabCounts& t = volume_layout.total;
    vm.grid.resize(t.owned);
    vm.positions.resize(t.owned);
    vm.tets.resize(t.tets);
    vm.tet_regions.resize(t.tets);
    vm.pyramids.resize(t.pyramids);
    vm.pyramid_regions.resize(t.pyramids);
    vm.prisms.resize(t.prisms);
    vm.prism_regions.resize(t.prisms);
    vm.face_triangles.resize(t.face_triangles);
    vm.face_triangle_labels.resize(t.face_triangles);
    vm.face_quads.resize(t.face_quads);
    vm.face_quad_labels.resize(t.face_quads);
    fresh.insert(fresh.end(), {Region(vm.grid), Region(vm.positions), Region(vm.tets),
                               Region(vm.tet_regions), Region(vm.pyramids),
                               Region(vm.pyramid_regions), Region(vm.prisms),
                               Region(vm.prism_regions), Region(vm.face_triangles),
                               Region(vm.face_triangle_labels), Region(vm.face_quads),
                               Region(vm.face_quad_labels)});
  }
  PrefaultInParallel(threads, fresh);

  // Pass 2: each slab's pieces straight into place, its plane vertices numbered by rank among
  // the keys the counting pass found.
  done = 0;
  struct Scratch {
    PlaneRanks surface_top, surface_bottom, volume_top, volume_bottom;
  };
  std::vector<std::unique_ptr<Scratch>> scratch(threads);
  const size_t plane_keys = extractor(0).plane_keys();
  MMT_RETURN_IF_ERROR(ParallelFor(threads, slabs, [&](int worker, int64_t k) -> absl::Status {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    if (scratch[worker] == nullptr) scratch[worker] = std::make_unique<Scratch>();
    Scratch& s = *scratch[worker];
    SurfaceTarget st;
    VolumeTarget vt;
    if (surface) {
      s.surface_top.Build(surface_keys[k], plane_keys);
      if (k > 0) s.surface_bottom.Build(surface_keys[k - 1], plane_keys);
      st.vertices = surface_layout.Vertices(k, mesh.grid, mesh.positions, transform, s.surface_top,
                                            s.surface_bottom);
      const SlabCounts& f = surface_layout.first[k];
      st.triangles = mesh.triangles.data() + f.triangles;
      st.labels = mesh.labels.data() + f.triangles;
    }
    if (vol) {
      s.volume_top.Build(volume_keys[k], plane_keys);
      if (k > 0) s.volume_bottom.Build(volume_keys[k - 1], plane_keys);
      vt.vertices = volume_layout.Vertices(k, vm.grid, vm.positions, transform, s.volume_top,
                                           s.volume_bottom);
      const SlabCounts& f = volume_layout.first[k];
      vt.tets = vm.tets.data() + f.tets;
      vt.tet_regions = vm.tet_regions.data() + f.tets;
      vt.pyramids = vm.pyramids.data() + f.pyramids;
      vt.pyramid_regions = vm.pyramid_regions.data() + f.pyramids;
      vt.prisms = vm.prisms.data() + f.prisms;
      vt.prism_regions = vm.prism_regions.data() + f.prisms;
      vt.face_triangles = vm.face_triangles.data() + f.face_triangles;
      vt.face_triangle_labels = vm.face_triangle_labels.data() + f.face_triangles;
      vt.face_quads = vm.face_quads.data() + f.face_quads;
      vt.face_quad_labels = vm.face_quad_labels.data() + f.face_quads;
    }
    SlabExtractor& x = extractor(worker);
    if (replay) {
      x.ExtractRecorded(volume.slice(k), volume.slice(k + 1), k, visits[k], &st);
      std::vector<CubeVisit>().swap(visits[k]);  // done with it
    } else {
      x.ExtractInPlace(volume.slice(k), volume.slice(k + 1), k, surface ? &st : nullptr,
                       vol ? &vt : nullptr);
    }
    if (surface) {
      SlabCounts made;
      made.triangles = st.triangle_count;
      MMT_RETURN_IF_ERROR(surface_layout.Check(k, st.vertices, made, "surface"));
    }
    if (vol) MMT_RETURN_IF_ERROR(volume_layout.Check(k, vt.vertices, vt.made, "volume"));
    progress(worker, 0.25, 1.0);
    return absl::OkStatus();
  }));
  return out;
}

}  // namespace mmt
