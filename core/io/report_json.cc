#include "core/io/report_json.h"

#include "core/io/atomic_file.h"
#include "core/io/output_file.h"
#include "nlohmann/json.hpp"

namespace mmt {
namespace {

using Json = nlohmann::ordered_json;

Json GeometryJson(const VolumeGeometry& g) {
  return Json{{"dims", g.dims},
              {"spacing", g.spacing},
              {"origin", g.origin},
              {"direction", g.direction}};
}

Json RegionsJson(const std::vector<RegionStatistics>& regions) {
  Json out = Json::array();
  for (const RegionStatistics& r : regions) {
    out.push_back({{"label", r.label},
                   {"triangles", r.triangles},
                   {"area_mm2", r.area_mm2},
                   {"volume_mm3", r.volume_mm3},
                   {"open_edges", r.open_edges},
                   {"nonmanifold_edges", r.nonmanifold_edges},
                   {"nonmanifold_vertices", r.nonmanifold_vertices}});
  }
  return out;
}

}  // namespace

std::string SummaryToJson(const MeshSummary& s) {
  Json input = GeometryJson(s.input_geometry);
  input["path"] = s.input_path;
  input["label_type"] = std::string(LabelTypeName(s.label_type));
  Json labels = Json::array();
  const double voxel = s.input_geometry.VoxelVolume();
  for (const auto& [label, count] : s.input_labels) {
    labels.push_back({{"label", label}, {"voxels", count}, {"volume_mm3", count * voxel}});
  }
  input["labels"] = labels;

  Json grid = GeometryJson(s.mesh_geometry);
  grid["downsample"] = s.downsample;
  if (s.crop.has_value()) {
    grid["crop"] = {{"begin", s.crop->begin}, {"end", s.crop->end}};
  } else {
    grid["crop"] = nullptr;
  }

  const Json unknown = nullptr;
  Json surface = {{"vertices", s.surface.vertices},
                  {"triangles", s.surface.triangles},
                  {"interfaces", s.measured ? Json(s.surface.interfaces) : unknown},
                  {"regions", s.measured ? RegionsJson(s.surface.regions) : unknown}};
  Json volume = nullptr;
  if (s.has_volume) {
    const VolumeStatistics& v = s.volume;
    Json vregions = Json::array();
    for (const VolumeRegionStatistics& r : v.regions) {
      vregions.push_back({{"label", r.label}, {"elements", r.cells}, {"volume_mm3", r.volume_mm3}});
    }
    const char* kind = v.worst_kind == CellKind::kTet ? "tetrahedron"
                       : v.worst_kind == CellKind::kPyramid ? "pyramid" : "prism";
    volume = {{"pure_tets", s.pure_tets},
              {"excluded_labels", s.excluded},
              {"vertices", v.vertices},
              {"elements", v.tets + v.pyramids + v.prisms},
              {"elements_by_type", {{"tetrahedra", v.tets}, {"pyramids", v.pyramids}, {"prisms", v.prisms}}},
              {"boundary_faces", {{"triangles", v.face_triangles}, {"quads", v.face_quads}}},
              {"regions", s.measured ? vregions : unknown},
              {"min_dihedral_deg", s.measured ? Json(v.min_dihedral_deg) : unknown},
              {"max_dihedral_deg", s.measured ? Json(v.max_dihedral_deg) : unknown},
              {"worst_element", !s.measured || v.worst_index < 0 ? Json(nullptr)
                                                  : Json{{"type", kind},
                                                         {"region", v.worst_region},
                                                         {"location", v.worst_centroid},
                                                         {"min_dihedral_deg", v.min_dihedral_deg}}},
              {"simplified", false}};
  }
  Json simplified = Json::array();
  for (const SimplifiedSummary& l : s.simplified) {
    const Json lregions = RegionsJson(l.surface.regions);
    simplified.push_back(
        {{"fraction", l.fraction},
         {"target_triangles", l.target_triangles > 0 ? Json(l.target_triangles) : Json(nullptr)},
         {"file", l.surface_path},
         {"vertices", l.surface.vertices},
         {"triangles", l.surface.triangles},
         {"max_collapse_error_mm", l.max_error_mm},
         {"triangle_shape",
          {{"min_angle_deg", l.shape.min_angle_deg},
           {"min_angle_p1_deg", l.shape.min_angle_p1_deg},
           {"min_angle_p5_deg", l.shape.min_angle_p5_deg},
           {"min_angle_median_deg", l.shape.min_angle_median_deg},
           {"max_angle_deg", l.shape.max_angle_deg}}},
         {"regions", lregions}});
  }
  Json fe = Json::array();
  for (const FeSummary& f : s.fe) {
    const VolumeStatistics& v = f.volume;
    Json fregions = Json::array();
    for (const VolumeRegionStatistics& r : v.regions) {
      fregions.push_back({{"label", r.label}, {"elements", r.cells}, {"volume_mm3", r.volume_mm3}});
    }
    fe.push_back(
        {{"fraction", f.fraction},
         {"target_triangles", f.target_triangles > 0 ? Json(f.target_triangles) : Json(nullptr)},
         {"file", f.path},
         {"excluded_labels", s.excluded},
         {"vertices", v.vertices},
         {"elements", v.tets},
         {"boundary_faces", v.face_triangles},
         {"regions", fregions},
         {"min_dihedral_deg", v.min_dihedral_deg},
         {"min_dihedral_p1_deg", f.min_dihedral_p1_deg},
         {"min_dihedral_p5_deg", f.min_dihedral_p5_deg},
         {"max_dihedral_deg", v.max_dihedral_deg},
         {"worst_element", v.worst_index < 0 ? Json(nullptr)
                                              : Json{{"type", "tetrahedron"},
                                                     {"region", v.worst_region},
                                                     {"location", v.worst_centroid},
                                                     {"min_dihedral_deg", v.min_dihedral_deg}}},
         {"seconds", f.seconds},
         {"tets_per_s", f.seconds > 0 ? Json(v.tets / f.seconds) : Json(nullptr)}});
  }
  Json timings = Json::object();
  for (const auto& [name, seconds] : s.timings) timings[name] = seconds;

  Json out = {{"input", input},
              {"mesh_grid", grid},
              {"threads", s.threads},
              {"surface", s.has_surface ? surface : Json(nullptr)},
              {"smoothing_limited_moves", s.smoothing_limited_moves},
              {"simplified", simplified},
              {"volume", volume},
              {"timings", timings}};
  if (!s.fe.empty()) out["fe_volumes"] = fe;
  if (!s.server_timings.empty()) {
    Json server = Json::object();
    for (const auto& [name, seconds] : s.server_timings) server[name] = seconds;
    out["server_timings"] = server;
  }
  if (!s.wire_encoding.empty()) {
    out["wire"] = {{"encoding", s.wire_encoding},
                   {"sent_bytes", s.wire_sent_bytes},
                   {"received_bytes", s.wire_received_bytes}};
  }
  return out.dump(2) + "\n";
}

absl::StatusOr<SurfaceStatistics> SurfaceStatisticsFromJson(const std::string& report) {
  const Json j = Json::parse(report, nullptr, false);
  if (j.is_discarded() || !j.contains("surface") || !j["surface"].is_object()) {
    return absl::DataLossError("the report holds no surface");
  }
  const Json& s = j["surface"];
  SurfaceStatistics out;
  if (!s.value("vertices", Json()).is_number() || !s.value("regions", Json()).is_array()) {
    return absl::DataLossError("the report's surface has no measures");
  }
  out.vertices = s["vertices"].get<int64_t>();
  out.triangles = s["triangles"].get<int64_t>();
  out.interfaces = s["interfaces"].get<int64_t>();
  for (const Json& r : s["regions"]) {
    RegionStatistics region;
    region.label = r["label"].get<int32_t>();
    region.triangles = r["triangles"].get<int64_t>();
    region.area_mm2 = r["area_mm2"].get<double>();
    region.volume_mm3 = r["volume_mm3"].get<double>();
    region.open_edges = r["open_edges"].get<int64_t>();
    region.nonmanifold_edges = r["nonmanifold_edges"].get<int64_t>();
    region.nonmanifold_vertices = r["nonmanifold_vertices"].get<int64_t>();
    out.regions.push_back(region);
  }
  return out;
}

absl::Status WriteSummaryJson(const std::string& path, const MeshSummary& summary) {
  const std::string text = SummaryToJson(summary);
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    out.Text(text);
    return out.Close();
  });
}

}  // namespace mmt
