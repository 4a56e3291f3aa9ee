// The JSON form of a MeshSummary (the CLI's --report file).
#ifndef MMT_CORE_IO_REPORT_JSON_H_
#define MMT_CORE_IO_REPORT_JSON_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/measure/mesh_summary.h"

namespace mmt {

// Keys: input {path, dims, spacing, origin, direction, label_type, labels [{label, voxels,
// volume_mm3}]}, mesh_grid {dims, spacing, origin, downsample, crop}, surface {vertices,
// triangles, interfaces, regions [{label, triangles, area_mm2, volume_mm3, open_edges,
// nonmanifold_edges, nonmanifold_vertices}]}, timings {read_s, extract_s, write_s, total_s, ...}.
std::string SummaryToJson(const MeshSummary& summary);

// The "surface" section of such a report, back (for a client that did not receive the
// extracted surface itself); DataLoss when it is missing or unmeasured.
absl::StatusOr<SurfaceStatistics> SurfaceStatisticsFromJson(const std::string& report);

absl::Status WriteSummaryJson(const std::string& path, const MeshSummary& summary);

}  // namespace mmt

#endif  // MMT_CORE_IO_REPORT_JSON_H_
