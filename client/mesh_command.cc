#include "client/mesh_command.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/progress_bar.h"
#include "core/execution_context.h"
#include "core/io/atomic_file.h"
#include "core/io/image_io.h"
#include "core/io/report_json.h"
#include "core/io/surface_writers.h"
#include "core/io/volume_writers.h"
#include "core/volume_statistics.h"
#include "core/mesh_pipeline.h"
#include "core/mesh_statistics.h"
#include "core/mesh_summary.h"
#include "core/thread_pool.h"
#include "spdlog/spdlog.h"

namespace mmt {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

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

absl::Status Validate(const MeshCommandOptions& o) {
  if (o.surface.empty() && o.region_surfaces.empty() && o.volume.empty()) {
    return absl::InvalidArgumentError(
        "nothing to write: give --surface FILE, --region-surfaces DIR and/or --volume FILE");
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
  if (o.threads < 0) return absl::InvalidArgumentError("--threads must be 0 (all cores) or more");
  if (o.downsample < 1) return absl::InvalidArgumentError("--downsample must be 1 or more");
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
  if (!o.surface.empty()) std::printf("wrote    %s\n", o.surface.c_str());
  if (!o.region_surfaces.empty()) {
    std::printf("wrote    %zu region surfaces in %s\n", s.surface.regions.size(),
                o.region_surfaces.c_str());
  }
  if (!o.volume.empty()) {
    for (const std::string& f : VolumeFilesOfPath(o.volume)) std::printf("wrote    %s\n", f.c_str());
  }
  if (!o.report.empty()) std::printf("wrote    %s\n", o.report.c_str());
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

absl::Status Run(const MeshCommandOptions& o) {
  const Clock::time_point start = Clock::now();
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
  const Clock::time_point read_done = Clock::now();

  MeshOptions mesh_options;
  mesh_options.threads = o.threads;
  mesh_options.downsample = o.downsample;
  mesh_options.surface = !o.surface.empty() || !o.region_surfaces.empty();
  mesh_options.volume = !o.volume.empty();
  mesh_options.pure_tets = o.pure_tets;
  mesh_options.exclude = *ParseLabelList(o.exclude);
  summary.has_surface = mesh_options.surface;
  summary.has_volume = mesh_options.volume;
  summary.pure_tets = o.pure_tets;
  summary.excluded = mesh_options.exclude;
  if (!o.crop.empty()) {
    absl::StatusOr<CropBox> box = ParseCropBox(o.crop, volume->geometry().dims);
    if (!box.ok()) return box.status();
    mesh_options.crop = *box;
    summary.crop = *box;
  }
  ExecutionContext context;
  context.set_progress_callback(
      [&progress](std::string_view phase, double f) { progress.Update(phase, f); });
  absl::StatusOr<MeshResult> result = MeshVolume(*volume, mesh_options, context);
  if (!result.ok()) return result.status();
  summary.mesh_geometry = result->mesh_geometry;
  const Clock::time_point extract_done = Clock::now();

  progress.Update("measuring", -1);
  if (summary.has_surface) summary.surface = ComputeSurfaceStatistics(result->surface, summary.threads);
  const Clock::time_point stats_done = Clock::now();
  if (summary.has_volume) summary.volume = ComputeVolumeStatistics(result->volume, summary.threads);
  const Clock::time_point volume_done = Clock::now();

  WrittenFiles written;
  progress.Update("writing", -1);
  if (!o.surface.empty()) {
    if (absl::Status s = WriteInterfaceMesh(o.surface, result->surface, o.binary); !s.ok()) return s;
    written.Add(o.surface);
  }
  if (!o.region_surfaces.empty()) {
    const RegionFormat format = *ParseRegionFormat(o.region_format);
    absl::StatusOr<std::vector<std::string>> paths =
        WriteRegionSurfaces(o.region_surfaces, result->surface, format);
    if (!paths.ok()) return paths.status();
    for (const std::string& p : *paths) written.Add(p);
  }
  if (!o.volume.empty()) {
    if (absl::Status s = WriteVolumeMesh(o.volume, result->volume, o.binary); !s.ok()) return s;
    for (const std::string& p : VolumeFilesOfPath(o.volume)) written.Add(p);
  }
  const Clock::time_point write_done = Clock::now();
  progress.Clear();

  summary.timings = {{"read_s", Seconds(start, read_done)},
                     {"extract_s", Seconds(read_done, extract_done)},
                     {"statistics_s", Seconds(extract_done, stats_done)}};
  if (summary.has_volume) summary.timings.push_back({"volume_s", Seconds(stats_done, volume_done)});
  summary.timings.push_back({"write_s", Seconds(volume_done, write_done)});
  summary.timings.push_back({"total_s", Seconds(start, Clock::now())});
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
