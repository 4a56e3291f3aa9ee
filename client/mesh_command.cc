#include "client/mesh_command.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/elapsed.h"
#include "client/progress_bar.h"
#include "client/remote_mesh.h"
#include "client/render_command.h"
#include "client/scale_out.h"
#include "core/execution_context.h"
#include "core/fe/fe_stage.h"
#include "core/fe/tetrahedral_mesher.h"
#include "core/io/atomic_file.h"
#include "core/io/flag_file.h"
#include "core/io/image_io.h"
#include "core/io/report_json.h"
#include "core/io/surface_writers.h"
#include "core/io/volume_writers.h"
#include "core/measure/mesh_statistics.h"
#include "core/measure/mesh_summary.h"
#include "core/measure/triangle_shape.h"
#include "core/measure/volume_statistics.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "core/refine/surface_simplification.h"
#include "core/refine/surface_smoothing.h"
#include "core/render/picture.h"
#include "core/render/preview.h"
#include "core/thread_pool.h"
#include "spdlog/spdlog.h"

namespace mmt {
namespace {

absl::StatusOr<std::vector<int32_t>> ParseLabelList(const std::string& text) {
  std::vector<int32_t> out;
  if (text == "none") return out;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    int32_t v;
    if (!absl::SimpleAtoi(part, &v)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--exclude '%s' must be a comma-separated list of labels or 'none'", text));
    }
    out.push_back(v);
  }
  return out;
}

// The levels asked for: --simplify "0.5,0.2,50000t" (fractions in (0, 1] and triangle counts
// with a "t") and --target-triangles N (one more count); none repeated.
struct Levels {
  std::vector<double> fractions;
  std::vector<int64_t> targets;
  bool empty() const { return fractions.empty() && targets.empty(); }
};
absl::StatusOr<Levels> ParseLevels(const std::string& text, int64_t target_triangles) {
  Levels out;
  const std::string bad = absl::StrFormat(
      "--simplify '%s' must be fractions of the triangles to keep, in (0, 1], and/or triangle "
      "counts, e.g. 0.5,0.2 or 50000t",
      text);
  auto add_target = [&](int64_t n) -> absl::Status {
    if (std::find(out.targets.begin(), out.targets.end(), n) != out.targets.end()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("--simplify '%s' repeats the count %d", text, n));
    }
    out.targets.push_back(n);
    return absl::OkStatus();
  };
  if (!text.empty()) {
    for (absl::string_view part : absl::StrSplit(text, ',')) {
      if (absl::EndsWith(part, "t")) {
        int64_t n;
        if (!absl::SimpleAtoi(part.substr(0, part.size() - 1), &n) || n < 1) {
          return absl::InvalidArgumentError(bad);
        }
        if (absl::Status s = add_target(n); !s.ok()) return s;
        continue;
      }
      double f;
      if (!absl::SimpleAtod(part, &f) || !(f > 0 && f <= 1)) return absl::InvalidArgumentError(bad);
      if (std::find(out.fractions.begin(), out.fractions.end(), f) != out.fractions.end()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("--simplify '%s' repeats a fraction", text));
      }
      out.fractions.push_back(f);
    }
  }
  if (target_triangles < 0)
    return absl::InvalidArgumentError("--target-triangles must be at least 1");
  if (target_triangles > 0) {
    if (absl::Status s = add_target(target_triangles); !s.ok()) return s;
  }
  return out;
}

absl::StatusOr<v1::Codec> ParseCodec(const std::string& name) {
  if (name == "none") return v1::CODEC_NONE;
  if (name == "deflate") return v1::CODEC_DEFLATE;
  if (name == "zstd") return v1::CODEC_ZSTD;
  return absl::InvalidArgumentError(
      absl::StrFormat("--codec '%s' must be none, deflate or zstd", name));
}

// OUT with the fraction before its extension: mouse.vtu -> mouse_0.2.vtu, regions -> regions_0.2.
// `path` with the level's name before its extension: "_0.2" for a fraction, "_50000t" for a
// triangle count.
std::string WithLevel(const std::string& path, double fraction, int64_t target_triangles) {
  const std::string tag = target_triangles > 0 ? absl::StrFormat("_%dt", target_triangles)
                                               : absl::StrFormat("_%g", fraction);
  const std::filesystem::path p(path);
  const std::string name = p.filename().string();
  const size_t dot = name.find('.');
  const std::string stem = dot == std::string::npos ? name : name.substr(0, dot);
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot);
  return (p.parent_path() / (stem + tag + ext)).string();
}

// Checks an output path before any work: known format, existing writable directory.
absl::Status CheckOutputPath(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return absl::NotFoundError(
        absl::StrFormat("cannot write '%s': directory '%s' does not exist", path, dir.string()));
  }
  if (fs::is_directory(path, ec)) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot write '%s': it is a directory", path));
  }
  return absl::OkStatus();
}

// --server's entries, empty ones dropped.
std::vector<std::string> ServerList(const std::string& flag) {
  return absl::StrSplit(flag, ',', absl::SkipWhitespace());
}

absl::Status Validate(const MeshCommandOptions& o) {
  if (o.surface.empty() && o.region_surfaces.empty() && o.volume.empty() && o.fe_volume.empty()) {
    return absl::InvalidArgumentError(
        "nothing to write: give --surface FILE, --region-surfaces DIR, --volume FILE and/or "
        "--fe-volume FILE");
  }
  if (!o.fe_volume.empty()) {
    if (absl::Status s = VolumeFormatOfPath(o.fe_volume).status(); !s.ok()) return s;
    for (const std::string& f : VolumeFilesOfPath(o.fe_volume)) {
      if (absl::Status s = CheckOutputPath(f); !s.ok()) return s;
    }
  }
  if (!(o.fe_quality >= 1.0)) {
    return absl::InvalidArgumentError("--fe-quality must be a radius-edge ratio of 1 or more");
  }
  if (!(o.fe_max_edge >= 0)) {
    return absl::InvalidArgumentError("--fe-max-edge must be a positive length in mm (0: no bound)");
  }
  if (o.fe_volume.empty() && (o.fe_max_edge != 0.0 || o.fe_quality != 1.5)) {
    return absl::InvalidArgumentError("--fe-max-edge and --fe-quality go with --fe-volume FILE");
  }
  if (!o.volume.empty()) {
    absl::StatusOr<VolumeFormat> format = VolumeFormatOfPath(o.volume);
    if (!format.ok()) return format.status();
    if (FormatNeedsTetrahedra(*format) && !o.pure_tets) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--volume %s holds tetrahedra only: add --pure-tets (the default mesh mixes "
          "tetrahedra, prisms and pyramids)",
          o.volume));
    }
    for (const std::string& f : VolumeFilesOfPath(o.volume)) {
      if (absl::Status s = CheckOutputPath(f); !s.ok()) return s;
    }
  } else if (o.pure_tets) {
    return absl::InvalidArgumentError("--pure-tets applies to the volume mesh: add --volume FILE");
  }
  if (!o.surface.empty()) {
    if (absl::Status s = SurfaceFormatOfPath(o.surface).status(); !s.ok()) return s;
    if (absl::Status s = CheckOutputPath(o.surface); !s.ok()) return s;
  }
  if (!o.region_surfaces.empty()) {
    if (absl::Status s = ParseRegionFormat(o.region_format).status(); !s.ok()) return s;
  }
  if (!o.report.empty()) {
    if (absl::Status s = CheckOutputPath(o.report); !s.ok()) return s;
  }
  if (!o.preview.empty()) {
    absl::StatusOr<PictureFormat> format = PictureFormatOfPath(o.preview);
    if (!format.ok()) return format.status();
    if (*format != PictureFormat::kPng) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--preview '%s' must be a .png (mmt render draws SVG and PDF)", o.preview));
    }
    if (absl::Status s = CheckOutputPath(o.preview); !s.ok()) return s;
    if (absl::Status s = ParsePictureSize(o.preview_size, "--preview-size").status(); !s.ok()) {
      return s;
    }
    if (!o.preview_cut.empty()) {
      if (absl::Status s = ParseAxis(o.preview_cut, "--preview-cut").status(); !s.ok()) return s;
    }
  } else if (!o.preview_cut.empty()) {
    return absl::InvalidArgumentError("--preview-cut goes with --preview OUT.png");
  }
  if (o.threads < 0) return absl::InvalidArgumentError("--threads must be 0 (all cores) or more");
  if (o.smooth < 0 || o.smooth_after < 0) {
    return absl::InvalidArgumentError("--smooth and --smooth-after take a number of iterations >= 0");
  }
  if (o.smooth_method != "sinc" && o.smooth_method != "taubin" && o.smooth_method != "laplacian") {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--smooth-method '%s' must be sinc, taubin or laplacian", o.smooth_method));
  }
  if (!(o.pass_band >= 0 && o.pass_band < kMaxPassBand)) {
    return absl::InvalidArgumentError("--pass-band must be in (0, 2), or 0 for the default");
  }
  if (std::isnan(o.max_move)) return absl::InvalidArgumentError("--max-move must be a distance in mm");
  if (!(o.lambda > 0 && o.lambda <= 1)) return absl::InvalidArgumentError("--lambda must be in (0, 1]");
  if (!(o.mu < 0 && o.mu > -1)) return absl::InvalidArgumentError("--mu must be in (-1, 0)");
  if (absl::Status s = ParseLevels(o.simplify, o.target_triangles).status(); !s.ok()) return s;
  if (!(o.max_error >= 0)) return absl::InvalidArgumentError("--max-error must be a positive distance in mm");
  if (!(o.max_distance >= 0)) {
    return absl::InvalidArgumentError("--max-distance must be a positive distance in mm");
  }
  if (!(o.min_angle >= 0 && o.min_angle < 60)) {
    return absl::InvalidArgumentError("--min-angle must be in [0, 60) degrees");
  }
  if ((!o.simplify.empty() || o.target_triangles > 0 || o.max_error > 0) && o.surface.empty() &&
      o.region_surfaces.empty() && o.fe_volume.empty()) {
    return absl::InvalidArgumentError(
        "--simplify and --max-error apply to surfaces (volume meshes are not simplified): add "
        "--surface FILE, --region-surfaces DIR or --fe-volume FILE");
  }
  if (o.smooth_after > 0 && o.simplify.empty() && o.target_triangles == 0 && o.max_error == 0) {
    return absl::InvalidArgumentError("--smooth-after smooths the simplified surface: add --simplify or --max-error");
  }
  if (o.downsample < 1) return absl::InvalidArgumentError("--downsample must be 1 or more");
  if (absl::Status s = ParseCodec(o.codec).status(); !s.ok()) return s;
  if (o.mesh_encoding != "compact" && o.mesh_encoding != "plain") {
    return absl::InvalidArgumentError(
        absl::StrFormat("--mesh-encoding '%s' must be compact or plain", o.mesh_encoding));
  }
  for (const std::string& server : ServerList(o.server)) {
    if (server.find(':') == std::string::npos) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "--server '%s' must be HOST:PORT, or several separated by commas", o.server));
    }
  }
  if (o.scale_out && ServerList(o.server).size() != 1) {
    return absl::InvalidArgumentError(
        "--scale-out splits the volume among the addresses of one --server HOST:PORT");
  }
  if (o.deadline < 0 || std::isnan(o.deadline)) {
    return absl::InvalidArgumentError("--deadline must be a positive number of seconds");
  }
  if (o.retries < 0) return absl::InvalidArgumentError("--retries must be 0 or more");
  if (o.chunk_kib < 64) return absl::InvalidArgumentError("--chunk-kib must be 64 or more");
  if ((o.tls || !o.tls_ca.empty() || !o.tls_cert.empty() || !o.token_file.empty()) && o.server.empty()) {
    return absl::InvalidArgumentError("--tls, --tls-ca, --tls-cert and --token-file go with --server");
  }
  if (o.tls_cert.empty() != o.tls_key.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  return ParseLabelList(o.exclude).status();
}

void PrintSummary(const MeshSummary& s, const MeshCommandOptions& o) {
  const VolumeGeometry& g = s.input_geometry;
  std::printf("input    %s: %ldx%ldx%ld %s, spacing %gx%gx%g mm, %zu labels\n",
              s.input_path.c_str(), static_cast<long>(g.dims[0]), static_cast<long>(g.dims[1]),
              static_cast<long>(g.dims[2]), std::string(LabelTypeName(s.label_type)).c_str(),
              g.spacing[0], g.spacing[1], g.spacing[2], s.input_labels.size());
  if (s.mesh_geometry.dims != g.dims) {
    const VolumeGeometry& m = s.mesh_geometry;
    std::printf("meshed   %ldx%ldx%ld grid, spacing %gx%gx%g mm\n", static_cast<long>(m.dims[0]),
                static_cast<long>(m.dims[1]), static_cast<long>(m.dims[2]), m.spacing[0],
                m.spacing[1], m.spacing[2]);
  }
  if (s.has_surface) {
    std::printf("surface  %ld vertices, %ld triangles, %ld interfaces\n",
                static_cast<long>(s.surface.vertices), static_cast<long>(s.surface.triangles),
                static_cast<long>(s.surface.interfaces));
    std::printf("  %8s %10s %14s %14s %12s\n", "region", "triangles", "area mm^2", "volume mm^3",
                "non-manifold");
    for (const RegionStatistics& r : s.surface.regions) {
      std::printf("  %8d %10ld %14.4f %14.4f %12ld\n", r.label, static_cast<long>(r.triangles),
                  r.area_mm2, r.volume_mm3,
                  static_cast<long>(r.nonmanifold_edges + r.nonmanifold_vertices + r.open_edges));
    }
  }
  if (s.has_volume) {
    const VolumeStatistics& v = s.volume;
    std::printf("volume   %ld vertices, %ld elements (%ld tetrahedra, %ld pyramids, %ld prisms), "
                "dihedral angles %.1f to %.1f degrees\n",
                static_cast<long>(v.vertices), static_cast<long>(v.tets + v.pyramids + v.prisms),
                static_cast<long>(v.tets), static_cast<long>(v.pyramids),
                static_cast<long>(v.prisms), v.min_dihedral_deg, v.max_dihedral_deg);
    for (const VolumeRegionStatistics& r : v.regions) {
      std::printf("  %8d %10ld elements %14.4f mm^3\n", r.label, static_cast<long>(r.cells),
                  r.volume_mm3);
    }
  }
  std::printf("timings ");
  for (const auto& [name, seconds] : s.timings) std::printf(" %s %.3f", name.c_str(), seconds);
  std::printf("\n");
  for (const SimplifiedSummary& l : s.simplified) {
    const std::string name = l.target_triangles > 0
                                 ? absl::StrFormat("%d triangles", l.target_triangles)
                                 : absl::StrFormat("%g", l.fraction);
    std::printf(
        "simplified to %s: %ld vertices, %ld triangles, largest collapse error %.4f mm, "
        "smallest angle %.1f deg (1st percentile %.1f, 5th %.1f)%s%s\n",
        name.c_str(), static_cast<long>(l.surface.vertices), static_cast<long>(l.surface.triangles),
        l.max_error_mm, l.shape.min_angle_deg, l.shape.min_angle_p1_deg, l.shape.min_angle_p5_deg,
        l.surface_path.empty() ? "" : ": ", l.surface_path.c_str());
  }
  if (!o.surface.empty() && s.simplified.size() <= 1) std::printf("wrote    %s\n", o.surface.c_str());
  if (!o.region_surfaces.empty()) {
    if (s.simplified.size() <= 1) {
      std::printf("wrote    %zu region surfaces in %s\n", s.surface.regions.size(),
                  o.region_surfaces.c_str());
    } else {
      for (const SimplifiedSummary& l : s.simplified) {
        std::printf("wrote    %zu region surfaces in %s\n", l.surface.regions.size(),
                    WithLevel(o.region_surfaces, l.fraction, l.target_triangles).c_str());
      }
    }
  }
  if (!o.volume.empty()) {
    for (const std::string& f : VolumeFilesOfPath(o.volume)) std::printf("wrote    %s\n", f.c_str());
  }
  for (const FeSummary& f : s.fe) {
    std::printf("fe mesh  %ld vertices, %ld tetrahedra in %.3f s (%.0f/s), smallest dihedral %.2f deg "
                "(1st percentile %.1f, 5th %.1f), largest %.1f\n",
                static_cast<long>(f.volume.vertices), static_cast<long>(f.volume.tets), f.seconds,
                f.seconds > 0 ? f.volume.tets / f.seconds : 0.0, f.volume.min_dihedral_deg,
                f.min_dihedral_p1_deg, f.min_dihedral_p5_deg, f.volume.max_dihedral_deg);
    for (const VolumeRegionStatistics& r : f.volume.regions) {
      std::printf("  %8d %10ld elements %14.4f mm^3\n", r.label, static_cast<long>(r.cells),
                  r.volume_mm3);
    }
    for (const std::string& p : VolumeFilesOfPath(f.path)) std::printf("wrote    %s\n", p.c_str());
  }
  if (!o.report.empty()) std::printf("wrote    %s\n", o.report.c_str());
  if (!o.preview.empty()) std::printf("wrote    %s\n", o.preview.c_str());
}

// Removes the files written so far when a later step fails: all outputs or none.
class WrittenFiles {
 public:
  ~WrittenFiles() {
    if (committed_) return;
    std::error_code ec;
    for (const std::string& p : paths_) std::filesystem::remove(p, ec);
  }
  void Add(const std::string& p) { paths_.push_back(p); }
  void Commit() { committed_ = true; }

 private:
  std::vector<std::string> paths_;
  bool committed_ = false;
};

// The TLS files and the token the flags name (the token from $MMT_TOKEN when no file is given).
absl::Status ReadRemoteSecrets(const MeshCommandOptions& o, RemoteOptions* remote) {
  auto read = [](const std::string& path, const char* flag, std::string* out) -> absl::Status {
    if (path.empty()) return absl::OkStatus();
    absl::StatusOr<std::string> text = ReadFlagFile(path, flag);
    if (!text.ok()) return text.status();
    *out = *std::move(text);
    return absl::OkStatus();
  };
  remote->tls = o.tls;
  if (absl::Status s = read(o.tls_ca, "--tls-ca", &remote->tls_ca); !s.ok()) return s;
  if (absl::Status s = read(o.tls_cert, "--tls-cert", &remote->tls_cert); !s.ok()) return s;
  if (absl::Status s = read(o.tls_key, "--tls-key", &remote->tls_key); !s.ok()) return s;
  if (!o.token_file.empty()) {
    if (absl::Status s = read(o.token_file, "--token-file", &remote->token); !s.ok()) return s;
  } else if (const char* env = std::getenv("MMT_TOKEN"); env != nullptr) {
    remote->token = env;
  }
  while (!remote->token.empty() && std::isspace(static_cast<unsigned char>(remote->token.back()))) {
    remote->token.pop_back();
  }
  return absl::OkStatus();
}

// What the flags ask for, in the core's terms (flags already validated).
absl::StatusOr<MeshJobOptions> JobOptionsFromFlags(const MeshCommandOptions& o,
                                                   const VolumeGeometry& input) {
  MeshJobOptions job;
  MeshOptions& m = job.mesh;
  m.threads = o.threads;
  m.downsample = o.downsample;
  // Smoothing a volume mesh moves its interface vertices with the surface: make both.
  m.surface = !o.surface.empty() || !o.region_surfaces.empty() || o.smooth > 0 || !o.fe_volume.empty();
  m.volume = !o.volume.empty();
  m.pure_tets = o.pure_tets;
  m.exclude = *ParseLabelList(o.exclude);
  if (!o.crop.empty()) {
    absl::StatusOr<CropBox> box = ParseCropBox(o.crop, input.dims);
    if (!box.ok()) return box.status();
    m.crop = *box;
  }
  job.smoothing.method = o.smooth_method == "laplacian" ? SmoothingMethod::kLaplacian
                         : o.smooth_method == "sinc"    ? SmoothingMethod::kSinc
                                                        : SmoothingMethod::kTaubin;
  job.smoothing.pass_band = o.pass_band;
  job.smoothing.max_move_mm = o.max_move;
  job.smoothing.lambda = o.lambda;
  job.smoothing.mu = o.mu;
  job.smoothing.iterations = o.smooth;
  const Levels levels = *ParseLevels(o.simplify, o.target_triangles);
  if (!levels.empty() || o.max_error > 0) {
    SimplifyOptions simplify;
    simplify.fractions = levels.fractions;
    simplify.target_triangles = levels.targets;
    if (o.max_error > 0) simplify.max_error_mm = o.max_error;
    simplify.min_angle_deg = o.min_angle;
    if (o.max_distance > 0) simplify.max_distance_mm = o.max_distance;
    job.simplify = simplify;
  }
  job.smooth_after = o.smooth_after;
  if (!o.fe_volume.empty()) {
    FeMeshOptions fe;
    fe.exclude = m.exclude;
    fe.max_edge_mm = o.fe_max_edge;
    fe.radius_edge_ratio = o.fe_quality;
    fe.threads = ResolveThreadCount(o.threads);
    job.fe = fe;
  }
  if (!o.preview.empty()) {
    PreviewOptions preview;
    std::tie(preview.width, preview.height) = *ParsePictureSize(o.preview_size, "--preview-size");
    if (!o.preview_cut.empty()) preview.cut_axis = *ParseAxis(o.preview_cut, "--preview-cut");
    job.preview = preview;
  }
  return job;
}

absl::Status Run(const MeshCommandOptions& o) {
  const StageClock::time_point start = StageClock::now();
  if (absl::Status s = Validate(o); !s.ok()) return s;
  MeshSummary summary;
  summary.input_path = o.input;
  summary.downsample = o.downsample;
  summary.threads = ResolveThreadCount(o.threads);

  ProgressBar progress(ProgressBar::StderrIsTerminal());
  progress.Update("reading", -1);
  absl::StatusOr<LabelVolume> volume = ReadLabelVolume(o.input);
  if (!volume.ok()) return volume.status();
  summary.input_geometry = volume->geometry();
  summary.label_type = volume->type();
  summary.input_labels =
      CountLabels(volume->bytes().data(), volume->type(), volume->geometry().voxel_count());
  const StageClock::time_point read_done = StageClock::now();

  absl::StatusOr<MeshJobOptions> job = JobOptionsFromFlags(o, volume->geometry());
  if (!job.ok()) return job.status();
  summary.has_surface = !o.surface.empty() || !o.region_surfaces.empty();
  summary.has_volume = job->mesh.volume;
  summary.pure_tets = o.pure_tets;
  summary.excluded = job->mesh.exclude;
  summary.crop = job->mesh.crop;
  absl::StatusOr<MeshResult> result;
  absl::StatusOr<RefinedMeshes> refined;
  std::optional<SurfaceStatistics> remote_surface;  // the extracted surface, when not sent
  std::string remote_preview;  // the server's picture (empty: draw it here)
  StageClock::time_point extract_done;
  std::optional<std::vector<FeLevelMesh>> remote_fe;  // the server's FE meshes
  if (o.server.empty()) {
    ExecutionContext context;
    context.set_progress_callback(
        [&progress](std::string_view phase, double f) { progress.Update(phase, f); });
    result = MeshVolume(*volume, job->mesh, context);
    if (!result.ok()) return result.status();
    extract_done = StageClock::now();
    refined = RefineMeshes(*job, context, &*result);
    if (!refined.ok()) return refined.status();
  } else {
    RemoteOptions remote;
    remote.server = o.server;
    remote.deadline_s = o.deadline;
    remote.retries = o.retries;
    remote.codec = *ParseCodec(o.codec);
    remote.chunk_bytes = static_cast<uint32_t>(o.chunk_kib) << 10;
    remote.mesh_encoding = o.mesh_encoding == "plain" ? v1::MESH_ENCODING_PLAIN : v1::MESH_ENCODING_COMPACT;
    absl::Status read = ReadRemoteSecrets(o, &remote);
    if (!read.ok()) return read;
    const auto show = [&progress](std::string_view phase, double f) { progress.Update(phase, f); };
    const auto note = [&progress](const std::string& line) {
      progress.Clear();
      spdlog::warn("{}", line);
    };
    std::vector<std::string> servers = ServerList(o.server);
    if (o.scale_out) {
      absl::StatusOr<std::vector<std::string>> addresses = ResolveServers(servers[0]);
      if (!addresses.ok()) return addresses.status();
      remote.tls_target_name = HostOfTarget(servers[0]);
      servers = *std::move(addresses);
    }
    // Scale-out smooths and simplifies here, after joining the pieces.
    const bool split = servers.size() > 1 || o.scale_out;
    // Pieces are not drawn by their servers: the preview of a split run is drawn here.
    MeshJobOptions pieces_job = *job;
    pieces_job.preview.reset();
    absl::StatusOr<RemoteMeshes> meshes =
        split ? MeshAcrossServers(*volume, pieces_job, remote, servers, show, note)
              : MeshRemotely(*volume, *job, remote, show, note);
    if (!meshes.ok()) return meshes.status();
    remote_preview = std::move(meshes->preview_png);
    if (job->fe.has_value() && !meshes->fe.empty()) remote_fe = std::move(meshes->fe);
    extract_done = StageClock::now();
    if (job->simplify.has_value() && summary.has_surface && !split) {
      absl::StatusOr<SurfaceStatistics> s = SurfaceStatisticsFromJson(meshes->server_report);
      if (!s.ok()) return s.status();
      remote_surface = *s;
    }
    result = std::move(meshes->result);
    refined = std::move(meshes->refined);
    summary.server_timings = meshes->server_timings;
    summary.wire_encoding = meshes->mesh_encoding == v1::MESH_ENCODING_COMPACT ? "compact" : "plain";
    summary.wire_sent_bytes = meshes->sent_bytes;
    summary.wire_received_bytes = meshes->received_bytes;
  }
  summary.mesh_geometry = result->mesh_geometry;
  summary.smoothing_limited_moves = refined->smoothing_limited_moves;
  const double smooth_s = refined->smooth_s, simplify_s = refined->simplify_s;
  const StageClock::time_point smooth_done = StageClock::now();

  progress.Update("measuring", -1);
  if (summary.has_surface) {
    summary.surface = remote_surface.has_value() ? *remote_surface
                                                 : ComputeSurfaceStatistics(result->surface, summary.threads);
  }
  const StageClock::time_point stats_done = StageClock::now();
  if (summary.has_volume) summary.volume = ComputeVolumeStatistics(result->volume, summary.threads);
  const StageClock::time_point volume_done = StageClock::now();
  const std::vector<SimplifyLevel>& levels = refined->levels;
  for (const SimplifyLevel& level : levels) {
    SimplifiedSummary s;
    s.fraction = level.fraction;
    s.target_triangles = level.target_triangles;
    s.max_error_mm = level.max_error_mm;
    s.surface = ComputeSurfaceStatistics(level.mesh, summary.threads);
    s.shape = ComputeTriangleShape(level.mesh);
    s.surface_path = o.surface.empty() || levels.size() == 1
                         ? o.surface
                         : WithLevel(o.surface, level.fraction, level.target_triangles);
    summary.simplified.push_back(s);
  }
  // The FE meshes: one per level (the surface itself without levels), named like the levels;
  // the server's when it made them, else made here (the same meshes either way).
  struct FeMesh {
    std::string path;
    VolumeMesh mesh;
  };
  std::vector<FeMesh> fe_meshes;
  const StageClock::time_point fe_start = StageClock::now();
  if (job->fe.has_value()) {
    std::vector<FeLevelMesh> made;
    if (remote_fe.has_value()) {
      made = *std::move(remote_fe);
    } else {
      progress.Update("tetrahedralizing", -1);
      ExecutionContext context;
      absl::StatusOr<std::vector<FeLevelMesh>> m =
          TetrahedralizeLevels(result->surface, levels, *job->fe, context);
      if (!m.ok()) return m.status();
      made = *std::move(m);
    }
    for (FeLevelMesh& f : made) {
      const std::string path =
          levels.size() <= 1 ? o.fe_volume : WithLevel(o.fe_volume, f.fraction, f.target_triangles);
      FeSummary s = SummarizeFeMesh(f, summary.threads);
      s.path = path;
      summary.fe.push_back(std::move(s));
      fe_meshes.push_back({path, std::move(f.mesh)});
    }
  }
  // The whole FE stage: the levels' shaping (in RefineMeshes) and their tetrahedralization.
  const double fe_s = refined->shape_s + Seconds(fe_start, StageClock::now());
  const StageClock::time_point simplified_done = StageClock::now();

  WrittenFiles written;
  progress.Update("writing", -1);
  // The surfaces written: the extracted one, or each simplified level.
  auto write_surfaces = [&](const InterfaceMesh& mesh, const std::string& surface,
                            const std::string& regions) -> absl::Status {
    if (!surface.empty()) {
      if (absl::Status s = WriteInterfaceMesh(surface, mesh, o.binary); !s.ok()) return s;
      written.Add(surface);
    }
    if (!regions.empty()) {
      absl::StatusOr<std::vector<std::string>> paths =
          WriteRegionSurfaces(regions, mesh, *ParseRegionFormat(o.region_format));
      if (!paths.ok()) return paths.status();
      for (const std::string& p : *paths) written.Add(p);
    }
    return absl::OkStatus();
  };
  if (levels.empty()) {
    if (absl::Status s = write_surfaces(result->surface, o.surface, o.region_surfaces); !s.ok()) return s;
  } else {
    for (const SimplifyLevel& level : levels) {
      const bool one = levels.size() == 1;
      const std::string surface =
          o.surface.empty() || one ? o.surface
                                   : WithLevel(o.surface, level.fraction, level.target_triangles);
      const std::string regions =
          o.region_surfaces.empty() || one
              ? o.region_surfaces
              : WithLevel(o.region_surfaces, level.fraction, level.target_triangles);
      if (absl::Status s = write_surfaces(level.mesh, surface, regions); !s.ok()) return s;
    }
  }
  if (!o.volume.empty()) {
    if (absl::Status s = WriteVolumeMesh(o.volume, result->volume, o.binary); !s.ok()) return s;
    for (const std::string& p : VolumeFilesOfPath(o.volume)) written.Add(p);
  }
  for (const FeMesh& f : fe_meshes) {
    if (absl::Status s = WriteVolumeMesh(f.path, f.mesh, o.binary); !s.ok()) return s;
    for (const std::string& p : VolumeFilesOfPath(f.path)) written.Add(p);
  }
  double preview_s = 0;
  if (!o.preview.empty()) {
    progress.Update("drawing", -1);
    const StageClock::time_point preview_start = StageClock::now();
    // The server's, or drawn here from the same meshes (the same bytes either way).
    absl::StatusOr<std::string> png = std::move(remote_preview);
    if (png->empty()) {
      // The surface written: the extracted one, or the last simplified level.
      const InterfaceMesh& drawn = levels.empty() ? result->surface : levels.back().mesh;
      png = RenderPreviewPng(drawn.num_triangles() > 0 ? &drawn : nullptr,
                             summary.has_volume ? &result->volume : nullptr, *volume,
                             *job->preview);
    }
    if (!png.ok()) return png.status();
    if (absl::Status s = WritePictureBytes(o.preview, *png); !s.ok()) return s;
    written.Add(o.preview);
    preview_s = Seconds(preview_start, StageClock::now());
  }
  const StageClock::time_point write_done = StageClock::now();
  progress.Clear();

  // Remote: the whole call (upload, meshing, download) as remote_s; the server's own phases
  // under server_timings.
  summary.timings = {{"read_s", Seconds(start, read_done)},
                     {o.server.empty() ? "extract_s" : "remote_s", Seconds(read_done, extract_done)},
                     {"smooth_s", smooth_s},
                     {"statistics_s", Seconds(smooth_done, stats_done)}};
  if (summary.has_volume) summary.timings.push_back({"volume_s", Seconds(stats_done, volume_done)});
  summary.timings.push_back({"simplify_s", simplify_s});
  if (!o.fe_volume.empty()) {
    summary.timings.push_back({"fe_s", fe_s});
    summary.timings.push_back({"fe_shape_s", refined->shape_s});  // of fe_s: the levels' shaping
  }
  summary.timings.push_back({"write_s", Seconds(simplified_done, write_done) - preview_s});
  if (!o.preview.empty()) summary.timings.push_back({"preview_s", preview_s});
  summary.timings.push_back({"total_s", Seconds(start, StageClock::now())});
  if (!o.report.empty()) {
    if (absl::Status s = WriteSummaryJson(o.report, summary); !s.ok()) return s;
  }
  written.Commit();
  if (!o.quiet) PrintSummary(summary, o);
  return absl::OkStatus();
}

}  // namespace

int RunMeshCommand(const MeshCommandOptions& options) {
  const absl::Status s = Run(options);
  if (!s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  return 0;
}

}  // namespace mmt
