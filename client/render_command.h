// `mmt render`: a picture (PNG, SVG, PDF) of a surface or volume mesh mmt wrote.
#ifndef MMT_CLIENT_RENDER_COMMAND_H_
#define MMT_CLIENT_RENDER_COMMAND_H_

#include <string>
#include <utility>

#include "absl/status/statusor.h"

namespace mmt {

struct RenderCommandOptions {
  std::string mesh;               // .vtu interface or volume mesh
  std::string output;             // .png, .svg or .pdf
  std::string view = "both";      // 3d, slices or both
  std::string labels;             // regions drawn in 3-D, comma-separated; empty: all but 0
  std::string cut;                // x, y, z or empty
  std::string volume_image;       // the label volume the mesh was made from, or empty
  std::string size = "1200x800";  // WIDTHxHEIGHT pixels
  bool quiet = false;
};

// Returns the process exit code (0 success, 1 failure with a one-line error on stderr).
int RunRenderCommand(const RenderCommandOptions& options);

// Axis of "x", "y" or "z".
absl::StatusOr<int> ParseAxis(const std::string& text, const char* flag);
// WIDTHxHEIGHT, e.g. 1200x800.
absl::StatusOr<std::pair<int, int>> ParsePictureSize(const std::string& text, const char* flag);

}  // namespace mmt

#endif  // MMT_CLIENT_RENDER_COMMAND_H_
