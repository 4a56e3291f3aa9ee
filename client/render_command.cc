#include "client/render_command.h"

#include <chrono>
#include <cstdio>
#include <tuple>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/elapsed.h"
#include "core/io/image_io.h"
#include "core/io/vtk_reader.h"
#include "core/render/picture.h"
#include "core/render/render_mesh.h"
#include "spdlog/spdlog.h"

namespace mmt {
namespace {

absl::Status Run(const RenderCommandOptions& o) {
  const StageClock::time_point start = StageClock::now();
  PictureOptions p;
  if (o.view == "3d") {
    p.view = PictureView::k3d;
  } else if (o.view == "slices") {
    p.view = PictureView::kSlices;
  } else if (o.view == "both") {
    p.view = PictureView::kBoth;
  } else {
    return absl::InvalidArgumentError(
        absl::StrFormat("--view '%s' must be 3d, slices or both", o.view));
  }
  if (p.view == PictureView::kSlices && o.volume_image.empty()) {
    return absl::InvalidArgumentError(
        "--view slices draws the label volume: add --volume-image INPUT (the volume meshed)");
  }
  if (!o.labels.empty()) {
    for (absl::string_view part : absl::StrSplit(o.labels, ',')) {
      int32_t v;
      if (!absl::SimpleAtoi(part, &v)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("--labels '%s' must be a comma-separated list of labels", o.labels));
      }
      p.labels.push_back(v);
    }
  }
  if (!o.cut.empty()) {
    absl::StatusOr<int> axis = ParseAxis(o.cut, "--cut");
    if (!axis.ok()) return axis.status();
    p.cut_axis = *axis;
  }
  absl::StatusOr<std::pair<int, int>> size = ParsePictureSize(o.size, "--size");
  if (!size.ok()) return size.status();
  std::tie(p.width, p.height) = *size;
  if (absl::Status s = PictureFormatOfPath(o.output).status(); !s.ok()) return s;

  absl::StatusOr<MeshFile> file = ReadMeshFile(o.mesh);
  if (!file.ok()) return file.status();
  std::optional<LabelVolume> volume;
  if (!o.volume_image.empty()) {
    absl::StatusOr<LabelVolume> v = ReadLabelVolume(o.volume_image);
    if (!v.ok()) return v.status();
    volume = *std::move(v);
  }
  const StageClock::time_point read_done = StageClock::now();
  const RenderMesh mesh = file->surface.has_value() ? RenderMeshOfSurface(*file->surface)
                                                    : RenderMeshOfVolume(*file->volume);
  p.title = absl::StrFormat(
      "%s: %d %s", o.mesh,
      file->surface.has_value() ? file->surface->num_triangles() : file->volume->num_cells(),
      file->surface.has_value() ? "triangles" : "elements");
  absl::StatusOr<Picture> picture = ComposePicture(mesh, volume ? &*volume : nullptr, p);
  if (!picture.ok()) return picture.status();
  if (absl::Status s = WritePicture(o.output, *picture); !s.ok()) return s;
  const StageClock::time_point done = StageClock::now();
  if (!o.quiet) {
    std::printf("rendered %zu faces (%zu regions) in %.3f s (reading %.3f s)\nwrote    %s\n",
                mesh.triangles.size(), mesh.regions.size(), Seconds(read_done, done),
                Seconds(start, read_done), o.output.c_str());
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<int> ParseAxis(const std::string& text, const char* flag) {
  if (text == "x") return 0;
  if (text == "y") return 1;
  if (text == "z") return 2;
  return absl::InvalidArgumentError(absl::StrFormat("%s '%s' must be x, y or z", flag, text));
}

absl::StatusOr<std::pair<int, int>> ParsePictureSize(const std::string& text, const char* flag) {
  std::vector<std::string> wh = absl::StrSplit(text, 'x');
  std::pair<int, int> out;
  if (wh.size() != 2 || !absl::SimpleAtoi(wh[0], &out.first) ||
      !absl::SimpleAtoi(wh[1], &out.second) || out.first < 320 || out.second < 240 ||
      out.first > 4096 || out.second > 4096) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s '%s' must be WIDTHxHEIGHT in pixels, from 320x240 to 4096x4096", flag, text));
  }
  return out;
}

int RunRenderCommand(const RenderCommandOptions& options) {
  const absl::Status s = Run(options);
  if (!s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  return 0;
}

}  // namespace mmt
