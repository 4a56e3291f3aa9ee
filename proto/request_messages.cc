#include "proto/request_messages.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace mmt {
namespace {

absl::StatusOr<LabelType> FromProto(v1::LabelType t) {
  switch (t) {
    case v1::LABEL_TYPE_UINT8:
      return LabelType::kUint8;
    case v1::LABEL_TYPE_UINT16:
      return LabelType::kUint16;
    case v1::LABEL_TYPE_INT16:
      return LabelType::kInt16;
    case v1::LABEL_TYPE_INT32:
      return LabelType::kInt32;
    default:
      return absl::InvalidArgumentError(absl::StrFormat(
          "header: label type %d is not uint8, uint16, int16 or int32", static_cast<int>(t)));
  }
}

v1::LabelType ToProto(LabelType t) {
  switch (t) {
    case LabelType::kUint8:
      return v1::LABEL_TYPE_UINT8;
    case LabelType::kUint16:
      return v1::LABEL_TYPE_UINT16;
    case LabelType::kInt16:
      return v1::LABEL_TYPE_INT16;
    case LabelType::kInt32:
      return v1::LABEL_TYPE_INT32;
  }
  return v1::LABEL_TYPE_UNSPECIFIED;
}

template <typename Repeated>
absl::Status ThreeOf(const Repeated& r, const char* field) {
  if (r.size() != 3) {
    return absl::InvalidArgumentError(
        absl::StrFormat("header: %s has %d values, not 3", field, r.size()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<VolumeRequest> ParseVolumeHeader(const v1::VolumeHeader& h) {
  VolumeRequest r;
  if (absl::Status s = ThreeOf(h.dims(), "dims"); !s.ok()) return s;
  if (absl::Status s = ThreeOf(h.spacing(), "spacing"); !s.ok()) return s;
  VolumeGeometry& g = r.geometry;
  for (int a = 0; a < 3; ++a) {
    g.dims[a] = h.dims(a);
    g.spacing[a] = h.spacing(a);
  }
  if (h.origin_size() != 0) {
    if (absl::Status s = ThreeOf(h.origin(), "origin"); !s.ok()) return s;
    for (int a = 0; a < 3; ++a) g.origin[a] = h.origin(a);
  }
  if (h.direction_size() != 0) {
    if (h.direction_size() != 9) {
      return absl::InvalidArgumentError(
          absl::StrFormat("header: direction has %d values, not 9", h.direction_size()));
    }
    for (int i = 0; i < 9; ++i) g.direction[i] = h.direction(i);
  }
  if (absl::Status s = ValidateGeometry(g); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("header: ", s.message()));
  }
  absl::StatusOr<LabelType> type = FromProto(h.label_type());
  if (!type.ok()) return type.status();
  r.type = *type;
  if (!v1::Codec_IsValid(h.codec())) {
    return absl::InvalidArgumentError(
        absl::StrFormat("header: codec %d is not none, deflate or zstd", static_cast<int>(h.codec())));
  }
  r.codec = h.codec();
  r.mesh_encoding = v1::MeshEncoding_IsValid(h.mesh_encoding()) ? h.mesh_encoding() : v1::MESH_ENCODING_PLAIN;

  const v1::MeshOptions& o = h.options();
  MeshJobOptions& job = r.job;
  job.mesh.threads = 0;
  job.mesh.surface = o.surface();
  job.mesh.volume = o.volume();
  job.mesh.pure_tets = o.pure_tets();
  if (o.has_exclude()) job.mesh.exclude.assign(o.exclude().labels().begin(), o.exclude().labels().end());
  job.mesh.downsample = o.downsample() <= 1 ? 1 : o.downsample();
  if (o.downsample() < 0) return absl::InvalidArgumentError("options: downsample must be 0, 1 or more");
  if (o.has_crop()) {
    if (absl::Status s = ThreeOf(o.crop().begin(), "crop.begin"); !s.ok()) return s;
    if (absl::Status s = ThreeOf(o.crop().end(), "crop.end"); !s.ok()) return s;
    CropBox box;
    for (int a = 0; a < 3; ++a) {
      box.begin[a] = o.crop().begin(a);
      box.end[a] = o.crop().end(a);
      if (box.begin[a] < 0 || box.end[a] > g.dims[a] || box.end[a] - box.begin[a] < 2) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "options: crop [%d, %d) along axis %d must lie in [0, %d) and span 2 voxels or more",
            box.begin[a], box.end[a], a, g.dims[a]));
      }
    }
    job.mesh.crop = box;
  }
  const v1::Smoothing& sm = o.smoothing();
  job.smoothing.iterations = sm.iterations();
  job.smoothing.method = sm.method() == v1::Smoothing::METHOD_LAPLACIAN ? SmoothingMethod::kLaplacian
                         : sm.method() == v1::Smoothing::METHOD_SINC    ? SmoothingMethod::kSinc
                                                                        : SmoothingMethod::kTaubin;
  if (!v1::Smoothing::Method_IsValid(sm.method())) {
    return absl::InvalidArgumentError("options: unknown smoothing method");
  }
  if (sm.lambda() != 0) job.smoothing.lambda = sm.lambda();
  if (sm.mu() != 0) job.smoothing.mu = sm.mu();
  if (sm.pass_band() != 0) job.smoothing.pass_band = sm.pass_band();
  job.smoothing.max_move_mm = sm.max_move_mm();
  if (o.has_preview()) {
    const v1::PreviewOptions& pv = o.preview();
    PreviewOptions preview;
    if (pv.width() != 0) preview.width = pv.width();
    if (pv.height() != 0) preview.height = pv.height();
    if (preview.width < 320 || preview.width > 4096 || preview.height < 240 ||
        preview.height > 4096) {
      return absl::InvalidArgumentError(
          "options: preview size must be from 320x240 to 4096x4096 pixels");
    }
    if (!v1::PreviewOptions::Cut_IsValid(pv.cut())) {
      return absl::InvalidArgumentError("options: unknown preview cut");
    }
    if (pv.cut() != v1::PreviewOptions::CUT_NONE) preview.cut_axis = static_cast<int>(pv.cut()) - 1;
    job.preview = preview;
  }
  if (o.has_simplification()) {
    const v1::Simplification& si = o.simplification();
    SimplifyOptions simplify;
    simplify.fractions.assign(si.fractions().begin(), si.fractions().end());
    simplify.target_triangles.assign(si.target_triangles().begin(), si.target_triangles().end());
    if (si.max_error_mm() != 0) simplify.max_error_mm = si.max_error_mm();
    if (si.max_distance_mm() > 0) simplify.max_distance_mm = si.max_distance_mm();
    if (si.max_distance_mm() < 0 || std::isnan(si.max_distance_mm())) {
      return absl::InvalidArgumentError("options: max_distance_mm must be 0 or more");
    }
    if (!(si.min_angle_deg() < 60)) {  // NaN too
      return absl::InvalidArgumentError(absl::StrFormat(
          "options: simplification.min_angle_deg is %g: it must be below 60 degrees (0: the "
          "default, 5; negative: no limit)",
          si.min_angle_deg()));
    }
    if (si.min_angle_deg() != 0) simplify.min_angle_deg = std::max(0.0, si.min_angle_deg());
    job.smooth_after = si.smooth_after();
    if (!simplify.fractions.empty() || !simplify.target_triangles.empty() ||
        si.max_error_mm() != 0) {
      job.simplify = simplify;
    }
  }
  if (o.has_fe() && o.fe().volume()) {
    const v1::FeOptions& fo = o.fe();
    FeMeshOptions fe;
    fe.exclude = job.mesh.exclude;
    if (!(fo.max_edge_mm() >= 0) || std::isinf(fo.max_edge_mm())) {  // NaN too
      return absl::InvalidArgumentError(
          absl::StrFormat("options: fe.max_edge_mm is %g: it must be a length in mm (0: no bound)",
                          fo.max_edge_mm()));
    }
    fe.max_edge_mm = fo.max_edge_mm();
    if (fo.quality() != 0) {
      if (!(fo.quality() >= 1.0) || std::isinf(fo.quality())) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "options: fe.quality is %g: it must be a radius-edge ratio of 1 or more (0: the "
            "default, 1.5)",
            fo.quality()));
      }
      fe.radius_edge_ratio = fo.quality();
    }
    job.fe = fe;
    job.mesh.surface = true;  // the FE meshes are made from (and sent with) the surface levels
  }
  // Smoothing a volume moves its interface vertices with the surface: make both.
  if (job.smoothing.iterations > 0 && job.mesh.volume) job.mesh.surface = true;
  if (absl::Status s = ValidateMeshJobOptions(job); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("options: ", s.message()));
  }
  if (h.has_piece()) {
    const SlicePiece piece = {h.piece().first_slice(), h.piece().end_slice()};
    if (absl::Status s = ValidatePiece(piece, g.dims[2]); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("header: ", s.message()));
    }
    if (job.mesh.crop.has_value() || job.mesh.downsample != 1 || NeedsWholeMesh(job)) {
      return absl::InvalidArgumentError(
          "header: a piece is meshed as it comes: crop and downsample before splitting the "
          "volume, smooth, simplify and tetrahedralize (fe) after joining the pieces");
    }
    job.mesh.piece = piece;
  }
  if (o.max_chunk_bytes() != 0) {
    if (o.max_chunk_bytes() < kMinChunkBytes) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "options: max_chunk_bytes %d is below the least, %d", o.max_chunk_bytes(), kMinChunkBytes));
    }
    r.max_chunk_bytes = o.max_chunk_bytes();
  }
  return r;
}

v1::VolumeHeader MakeVolumeHeader(const VolumeRequest& r) {
  v1::VolumeHeader h;
  const VolumeGeometry& g = r.geometry;
  for (int a = 0; a < 3; ++a) {
    h.add_dims(g.dims[a]);
    h.add_spacing(g.spacing[a]);
    h.add_origin(g.origin[a]);
  }
  for (double d : g.direction) h.add_direction(d);
  h.set_label_type(ToProto(r.type));
  h.set_codec(r.codec);
  h.set_mesh_encoding(r.mesh_encoding);
  v1::MeshOptions* o = h.mutable_options();
  const MeshJobOptions& job = r.job;
  o->set_surface(job.mesh.surface);
  o->set_volume(job.mesh.volume);
  o->set_pure_tets(job.mesh.pure_tets);
  for (int32_t l : job.mesh.exclude) o->mutable_exclude()->add_labels(l);
  o->mutable_exclude();  // present even when empty: "none"
  o->set_downsample(job.mesh.downsample);
  if (job.mesh.crop.has_value()) {
    for (int a = 0; a < 3; ++a) {
      o->mutable_crop()->add_begin(job.mesh.crop->begin[a]);
      o->mutable_crop()->add_end(job.mesh.crop->end[a]);
    }
  }
  v1::Smoothing* sm = o->mutable_smoothing();
  sm->set_iterations(job.smoothing.iterations);
  sm->set_method(job.smoothing.method == SmoothingMethod::kLaplacian ? v1::Smoothing::METHOD_LAPLACIAN
                 : job.smoothing.method == SmoothingMethod::kSinc    ? v1::Smoothing::METHOD_SINC
                                                                     : v1::Smoothing::METHOD_TAUBIN);
  sm->set_pass_band(job.smoothing.pass_band);
  sm->set_max_move_mm(std::isinf(job.smoothing.max_move_mm) ? -1.0 : job.smoothing.max_move_mm);
  sm->set_lambda(job.smoothing.lambda);
  sm->set_mu(job.smoothing.mu);
  if (job.simplify.has_value()) {
    v1::Simplification* si = o->mutable_simplification();
    for (double f : job.simplify->fractions) si->add_fractions(f);
    for (int64_t n : job.simplify->target_triangles) si->add_target_triangles(n);
    if (std::isfinite(job.simplify->max_error_mm)) si->set_max_error_mm(job.simplify->max_error_mm);
    if (job.simplify->max_distance_mm > 0) si->set_max_distance_mm(job.simplify->max_distance_mm);
    si->set_min_angle_deg(job.simplify->min_angle_deg > 0 ? job.simplify->min_angle_deg : -1);
    si->set_smooth_after(job.smooth_after);
  }
  if (job.preview.has_value()) {
    v1::PreviewOptions* pv = o->mutable_preview();
    pv->set_width(job.preview->width);
    pv->set_height(job.preview->height);
    pv->set_cut(job.preview->cut_axis.has_value()
                    ? static_cast<v1::PreviewOptions::Cut>(*job.preview->cut_axis + 1)
                    : v1::PreviewOptions::CUT_NONE);
  }
  if (job.fe.has_value()) {
    v1::FeOptions* fe = o->mutable_fe();
    fe->set_volume(true);
    fe->set_max_edge_mm(job.fe->max_edge_mm);
    fe->set_quality(job.fe->radius_edge_ratio);
  }
  o->set_max_chunk_bytes(r.max_chunk_bytes);
  if (job.mesh.piece.has_value()) {
    h.mutable_piece()->set_first_slice(job.mesh.piece->first_slice);
    h.mutable_piece()->set_end_slice(job.mesh.piece->end_slice);
  }
  return h;
}

}  // namespace mmt
