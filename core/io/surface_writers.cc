#include "core/io/surface_writers.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "core/grid/label_volume.h"
#include "core/io/atomic_file.h"
#include "core/io/gmsh_writer.h"
#include "core/io/output_file.h"
#include "core/io/vtk_writer.h"

namespace mmt {
namespace {

// One line of a text format: PREFIX A B C, newline.
template <typename T>
void TextRow(OutputFile& out, std::string_view prefix, T a, T b, T c) {
  out.Text(prefix);
  out.Number(a);
  out.Text(" ");
  out.Number(b);
  out.Text(" ");
  out.Number(c);
  out.Text("\n");
}

std::span<const int32_t> Flat(std::span<const Triangle> t) {
  return {reinterpret_cast<const int32_t*>(t.data()), t.size() * 3};
}
std::span<const int32_t> Flat(std::span<const LabelPair> l) {
  return {reinterpret_cast<const int32_t*>(l.data()), l.size() * 2};
}

absl::Status WriteVtkSurface(const std::string& path, const InterfaceMesh& mesh, bool legacy) {
  std::vector<int32_t> offsets(mesh.num_triangles());
  for (size_t t = 0; t < offsets.size(); ++t) offsets[t] = static_cast<int32_t>(3 * (t + 1));
  const std::vector<uint8_t> types(mesh.num_triangles(), kVtkTriangle);
  VtkGrid grid{mesh.positions, Flat(mesh.triangles), offsets, types,
               {VtkCellArray{"labels", 2, Flat(mesh.labels)}}};
  if (legacy) return WriteLegacyVtk(path, grid, "mmt interface mesh");
  return WriteVtu(path, grid);
}

absl::Status WritePlySurface(const std::string& path, const InterfaceMesh& mesh) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    out.Text(absl::StrFormat(
        "ply\nformat binary_little_endian 1.0\n"
        "comment mmt interface mesh: each face's normal points from label0 into label1 "
        "(-1 = outside the volume)\n"
        "element vertex %d\nproperty double x\nproperty double y\nproperty double z\n"
        "element face %d\nproperty list uchar int vertex_indices\nproperty int label0\n"
        "property int label1\nend_header\n",
        mesh.num_vertices(), mesh.num_triangles()));
    for (const Vec3& p : mesh.positions) out.Write(p.data(), sizeof(Vec3));
    for (size_t t = 0; t < mesh.num_triangles(); ++t) {
      out.Little<uint8_t>(3);
      out.Write(mesh.triangles[t].data(), sizeof(Triangle));
      out.Write(mesh.labels[t].data(), sizeof(LabelPair));
    }
    return out.Close();
  });
}

absl::Status WriteMshSurface(const std::string& path, const InterfaceMesh& mesh, bool binary) {
  // One entity per label pair, in increasing pair order.
  std::map<std::pair<int32_t, int32_t>, int> tag_of;
  for (const LabelPair& l : mesh.labels) tag_of.emplace(std::make_pair(l[0], l[1]), 0);
  GmshMesh gm;
  gm.nodes = mesh.positions;
  int tag = 0;
  for (auto& [pair, t] : tag_of) {
    t = ++tag;
    gm.entities.push_back({2, t, t, LabelPairName({pair.first, pair.second})});
    gm.blocks.push_back({2, t, kGmshTriangle, 3, {}});
  }
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const int e = tag_of[{mesh.labels[t][0], mesh.labels[t][1]}] - 1;
    gm.blocks[e].nodes.insert(gm.blocks[e].nodes.end(), mesh.triangles[t].begin(),
                              mesh.triangles[t].end());
  }
  return WriteGmsh(path, gm, binary);
}

}  // namespace

std::string LabelPairName(const LabelPair& pair) {
  if (pair[1] == kOutsideLabel) return absl::StrFormat("%d_outside", pair[0]);
  return absl::StrFormat("%d_%d", pair[0], pair[1]);
}

absl::StatusOr<SurfaceFormat> SurfaceFormatOfPath(const std::string& path) {
  if (absl::EndsWithIgnoreCase(path, ".vtu")) return SurfaceFormat::kVtu;
  if (absl::EndsWithIgnoreCase(path, ".vtk")) return SurfaceFormat::kVtk;
  if (absl::EndsWithIgnoreCase(path, ".ply")) return SurfaceFormat::kPly;
  if (absl::EndsWithIgnoreCase(path, ".msh")) return SurfaceFormat::kMsh;
  return absl::InvalidArgumentError(absl::StrFormat(
      "cannot write surface '%s': unknown format (expected .vtu, .vtk, .ply or .msh)", path));
}

absl::Status WriteInterfaceMesh(const std::string& path, const InterfaceMesh& mesh, bool binary) {
  absl::StatusOr<SurfaceFormat> format = SurfaceFormatOfPath(path);
  if (!format.ok()) return format.status();
  switch (*format) {
    case SurfaceFormat::kVtu:
      return WriteVtkSurface(path, mesh, false);
    case SurfaceFormat::kVtk:
      return WriteVtkSurface(path, mesh, true);
    case SurfaceFormat::kPly:
      return WritePlySurface(path, mesh);
    case SurfaceFormat::kMsh:
      return WriteMshSurface(path, mesh, binary);
  }
  return absl::InternalError("unreachable");
}

absl::StatusOr<RegionFormat> ParseRegionFormat(std::string_view name) {
  if (name == "stl") return RegionFormat::kStl;
  if (name == "obj") return RegionFormat::kObj;
  if (name == "ply") return RegionFormat::kPly;
  if (name == "off") return RegionFormat::kOff;
  return absl::InvalidArgumentError(absl::StrFormat(
      "unknown region surface format '%s' (expected stl, obj, ply or off)", std::string(name)));
}

std::string_view RegionFormatExtension(RegionFormat format) {
  switch (format) {
    case RegionFormat::kStl:
      return "stl";
    case RegionFormat::kObj:
      return "obj";
    case RegionFormat::kPly:
      return "ply";
    case RegionFormat::kOff:
      return "off";
  }
  return "";
}

absl::Status WriteRegionSurface(const std::string& path, const RegionSurface& s,
                                RegionFormat format) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status st = out.Open(temp); !st.ok()) return st;
    switch (format) {
      case RegionFormat::kStl: {
        char header[80] = {};
        const std::string h = absl::StrFormat("mmt region %d, outward normals", s.label);
        std::memcpy(header, h.data(), std::min<size_t>(h.size(), 80));
        out.Write(header, 80);
        out.Little<uint32_t>(static_cast<uint32_t>(s.triangles.size()));
        for (const Triangle& t : s.triangles) {
          const Vec3 &a = s.positions[t[0]], &b = s.positions[t[1]], &c = s.positions[t[2]];
          const Vec3 u = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
          const Vec3 v = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
          Vec3 n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
          const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          for (double& x : n) x = len > 0 ? x / len : 0.0;
          for (double x : n) out.Little<float>(static_cast<float>(x));
          for (const Vec3* p : {&a, &b, &c}) {
            for (double x : *p) out.Little<float>(static_cast<float>(x));
          }
          out.Little<uint16_t>(0);
        }
        break;
      }
      case RegionFormat::kObj: {
        out.Text(absl::StrFormat("# mmt region %d, outward normals (counter-clockwise faces)\n",
                                 s.label));
        for (const Vec3& p : s.positions) TextRow(out, "v ", p[0], p[1], p[2]);
        for (const Triangle& t : s.triangles) TextRow(out, "f ", t[0] + 1, t[1] + 1, t[2] + 1);
        break;
      }
      case RegionFormat::kOff: {
        out.Text(absl::StrFormat("OFF\n%d %d 0\n", s.positions.size(), s.triangles.size()));
        for (const Vec3& p : s.positions) TextRow(out, "", p[0], p[1], p[2]);
        for (const Triangle& t : s.triangles) TextRow(out, "3 ", t[0], t[1], t[2]);
        break;
      }
      case RegionFormat::kPly: {
        out.Text(absl::StrFormat(
            "ply\nformat binary_little_endian 1.0\ncomment mmt region %d, outward normals\n"
            "element vertex %d\nproperty double x\nproperty double y\nproperty double z\n"
            "element face %d\nproperty list uchar int vertex_indices\nend_header\n",
            s.label, s.positions.size(), s.triangles.size()));
        for (const Vec3& p : s.positions) out.Write(p.data(), sizeof(Vec3));
        for (const Triangle& t : s.triangles) {
          out.Little<uint8_t>(3);
          out.Write(t.data(), sizeof(Triangle));
        }
        break;
      }
    }
    return out.Close();
  });
}

absl::StatusOr<std::vector<std::string>> WriteRegionSurfaces(const std::string& dir,
                                                             const InterfaceMesh& mesh,
                                                             RegionFormat format) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::PermissionDeniedError(
        absl::StrFormat("cannot create region surface directory '%s'", dir));
  }
  std::vector<std::string> paths;
  for (const RegionSurface& s : ExtractRegionSurfaces(mesh)) {
    const std::string path = (std::filesystem::path(dir) /
                              absl::StrFormat("region_%d.%s", s.label,
                                              std::string(RegionFormatExtension(format))))
                                 .string();
    if (absl::Status st = WriteRegionSurface(path, s, format); !st.ok()) return st;
    paths.push_back(path);
  }
  return paths;
}

}  // namespace mmt
