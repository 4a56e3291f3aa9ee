#include "core/mesh_job.h"

#include <chrono>
#include <cmath>
#include <optional>

#include "absl/strings/str_format.h"
#include "core/fe/fe_stage.h"
#include "core/packed_ints.h"
#include "core/thread_pool.h"

namespace mmt {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// The volume mesh's arrays that smoothing does not read (the cells' regions, the boundary
// faces and their labels: about a fifth of a lattice mesh), packed while it runs and put back,
// unchanged, when this goes (on every return).
class PackedVolumeExtras {
 public:
  explicit PackedVolumeExtras(VolumeMesh* volume) : volume_(volume) {
    Pack(&volume_->tet_regions, &tet_regions_);
    Pack(&volume_->pyramid_regions, &pyramid_regions_);
    Pack(&volume_->prism_regions, &prism_regions_);
    Pack(&volume_->face_triangles, &face_triangles_);
    Pack(&volume_->face_triangle_labels, &face_triangle_labels_);
    Pack(&volume_->face_quads, &face_quads_);
    Pack(&volume_->face_quad_labels, &face_quad_labels_);
  }
  ~PackedVolumeExtras() {
    Unpack(tet_regions_, &volume_->tet_regions);
    Unpack(pyramid_regions_, &volume_->pyramid_regions);
    Unpack(prism_regions_, &volume_->prism_regions);
    Unpack(face_triangles_, &volume_->face_triangles);
    Unpack(face_triangle_labels_, &volume_->face_triangle_labels);
    Unpack(face_quads_, &volume_->face_quads);
    Unpack(face_quad_labels_, &volume_->face_quad_labels);
  }
  PackedVolumeExtras(const PackedVolumeExtras&) = delete;
  PackedVolumeExtras& operator=(const PackedVolumeExtras&) = delete;

 private:
  // Elements of int32_t or arrays of them, as one run of int32_t.
  template <typename T>
  static constexpr size_t kInts = sizeof(T) / sizeof(int32_t);
  template <typename T>
  static void Pack(Buffer<T>* from, PackedInts* to) {
    static_assert(sizeof(T) % sizeof(int32_t) == 0 && alignof(T) == alignof(int32_t));
    *to = PackedInts(reinterpret_cast<const int32_t*>(from->data()), from->size() * kInts<T>);
    Buffer<T>().swap(*from);
  }
  template <typename T>
  static void Unpack(const PackedInts& from, Buffer<T>* to) {
    to->resize(from.size() / kInts<T>);
    from.Unpack(reinterpret_cast<int32_t*>(to->data()));
  }

  VolumeMesh* volume_;
  PackedInts tet_regions_, pyramid_regions_, prism_regions_, face_triangles_,
      face_triangle_labels_, face_quads_, face_quad_labels_;
};

}  // namespace

absl::Status ValidateMeshJobOptions(const MeshJobOptions& o) {
  if (o.mesh.downsample < 1) return absl::InvalidArgumentError("downsample must be 1 or more");
  if (!o.mesh.surface && !o.mesh.volume) {
    return absl::InvalidArgumentError("nothing to make: ask for the surface, the volume or both");
  }
  if (o.mesh.pure_tets && !o.mesh.volume) {
    return absl::InvalidArgumentError("pure tetrahedra apply to the volume mesh: ask for it");
  }
  const SmoothingOptions& s = o.smoothing;
  if (s.iterations < 0 || o.smooth_after < 0) {
    return absl::InvalidArgumentError("smoothing iterations must be 0 or more");
  }
  if (!(s.lambda > 0 && s.lambda <= 1)) {
    return absl::InvalidArgumentError(absl::StrFormat("lambda %g must be in (0, 1]", s.lambda));
  }
  if (!(s.mu < 0 && s.mu > -1)) {
    return absl::InvalidArgumentError(absl::StrFormat("mu %g must be in (-1, 0)", s.mu));
  }
  if (!(s.pass_band >= 0 && s.pass_band < kMaxPassBand)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("pass band %g must be in (0, 2), or 0 for the default", s.pass_band));
  }
  if (std::isnan(s.max_move_mm)) return absl::InvalidArgumentError("the largest move is NaN");
  if (o.simplify.has_value()) {
    const SimplifyOptions& f = *o.simplify;
    if (!o.mesh.surface) return absl::InvalidArgumentError("simplification applies to the surface: ask for it");
    if (f.fractions.empty() && f.target_triangles.empty() && !std::isfinite(f.max_error_mm)) {
      return absl::InvalidArgumentError(
          "simplification needs fractions, triangle counts, a largest error, or some of them");
    }
    for (size_t i = 0; i < f.target_triangles.size(); ++i) {
      if (f.target_triangles[i] < 1) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "simplification target %d triangles must be at least 1", f.target_triangles[i]));
      }
      for (size_t j = 0; j < i; ++j) {
        if (f.target_triangles[j] == f.target_triangles[i]) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "simplification target %d triangles is repeated", f.target_triangles[i]));
        }
      }
    }
    for (size_t i = 0; i < f.fractions.size(); ++i) {
      if (!(f.fractions[i] > 0 && f.fractions[i] <= 1)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("simplification fraction %g must be in (0, 1]", f.fractions[i]));
      }
      for (size_t j = 0; j < i; ++j) {
        if (f.fractions[j] == f.fractions[i]) {
          return absl::InvalidArgumentError(
              absl::StrFormat("simplification fraction %g is repeated", f.fractions[i]));
        }
      }
    }
    if (!(f.max_error_mm > 0)) return absl::InvalidArgumentError("the largest error must be positive");
    if (!(f.min_angle_deg >= 0 && f.min_angle_deg < 60)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("smallest angle %g must be in [0, 60) degrees", f.min_angle_deg));
    }
    if (std::isnan(f.max_distance_mm)) return absl::InvalidArgumentError("the largest distance is NaN");
  } else if (o.smooth_after > 0) {
    return absl::InvalidArgumentError("smoothing after simplification needs simplification");
  }
  return absl::OkStatus();
}

absl::StatusOr<RefinedMeshes> RefineMeshes(const MeshJobOptions& options,
                                           const ExecutionContext& context, MeshResult* result) {
  RefinedMeshes out;
  const int threads = ResolveThreadCount(options.mesh.threads);
  SmoothingOptions smoothing = options.smoothing;
  smoothing.threads = threads;
  auto t0 = std::chrono::steady_clock::now();
  if (smoothing.iterations > 0) {
    SmoothingReport report;
    VolumeMesh* volume = result->volume.num_cells() > 0 ? &result->volume : nullptr;
    std::optional<PackedVolumeExtras> packed;
    if (volume != nullptr) packed.emplace(volume);
    if (absl::Status s = SmoothMeshes(result->mesh_geometry, smoothing, context, &result->surface,
                                      volume, &report);
        !s.ok()) {
      return s;
    }
    out.smoothing_limited_moves = report.limited_moves;
  }
  out.smooth_s = SecondsSince(t0);
  if (!options.simplify.has_value()) return out;
  t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::vector<SimplifyLevel>> levels = SimplifyInterfaceMesh(
      result->surface, result->mesh_geometry, *options.simplify, context, threads);
  if (!levels.ok()) return levels.status();
  out.levels = std::move(levels).value();
  out.simplify_s = SecondsSince(t0);
  if (options.smooth_after > 0) {
    t0 = std::chrono::steady_clock::now();
    smoothing.iterations = options.smooth_after;
    for (SimplifyLevel& level : out.levels) {
      if (absl::Status s =
              SmoothMeshes(result->mesh_geometry, smoothing, context, &level.mesh, nullptr, nullptr);
          !s.ok()) {
        return s;
      }
    }
    out.smooth_s += SecondsSince(t0);
  }
  if (options.fe.has_value()) {
    t0 = std::chrono::steady_clock::now();
    absl::StatusOr<int64_t> flips = ShapeLevelsForFe(
        result->surface, result->mesh_geometry, options.simplify->max_distance_mm,
        options.fe->exclude, context, &out.levels, threads);
    if (!flips.ok()) return flips.status();
    out.shape_flips = *flips;
    out.shape_s = SecondsSince(t0);
  }
  return out;
}

}  // namespace mmt
