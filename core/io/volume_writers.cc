#include "core/io/volume_writers.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <functional>
#include <set>
#include <tuple>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "core/grid/label_volume.h"
#include "core/io/atomic_file.h"
#include "core/io/gmsh_writer.h"
#include "core/io/output_file.h"
#include "core/io/surface_writers.h"
#include "core/io/vtk_writer.h"

namespace mmt {
namespace {

constexpr char kMmcPrefix[] = "mmc:";

std::string MmcFile(const std::string& path, const char* kind) {
  const std::filesystem::path p(path.substr(sizeof(kMmcPrefix) - 1));
  return (p.parent_path() / (std::string(kind) + "_" + p.filename().string() + ".dat")).string();
}

// Label pairs of the faces, sorted, with 1-based indices.
std::map<std::pair<int32_t, int32_t>, int> PairIndex(const VolumeMesh& m) {
  std::map<std::pair<int32_t, int32_t>, int> index;
  for (const LabelPair& l : m.face_triangle_labels) index.emplace(std::make_pair(l[0], l[1]), 0);
  for (const LabelPair& l : m.face_quad_labels) index.emplace(std::make_pair(l[0], l[1]), 0);
  int n = 0;
  for (auto& [pair, i] : index) i = ++n;
  return index;
}

std::set<int32_t> Labels(const VolumeMesh& m) {
  std::set<int32_t> labels(m.tet_regions.begin(), m.tet_regions.end());
  labels.insert(m.pyramid_regions.begin(), m.pyramid_regions.end());
  labels.insert(m.prism_regions.begin(), m.prism_regions.end());
  return labels;
}

template <typename F>
absl::Status WriteText(const std::string& path, F body) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    body(out);
    return out.Close();
  });
}

void Coordinates(OutputFile& out, const Vec3& p, const char* sep) {
  out.Number(p[0]);
  out.Text(sep);
  out.Number(p[1]);
  out.Text(sep);
  out.Number(p[2]);
}

// Writes a list of 1-based node ids separated by `sep`.
template <size_t N>
void Ids(OutputFile& out, const std::array<int32_t, N>& ids, const char* sep) {
  for (size_t k = 0; k < N; ++k) {
    if (k > 0) out.Text(sep);
    out.Number(int64_t{ids[k]} + 1);
  }
}

absl::Status WriteVtuVolume(const std::string& path, const VolumeMesh& m) {
  std::vector<int32_t> connectivity, offsets, regions;
  std::vector<uint8_t> types;
  connectivity.reserve(4 * m.tets.size() + 5 * m.pyramids.size() + 6 * m.prisms.size());
  for (size_t c = 0; c < m.tets.size(); ++c) {
    connectivity.insert(connectivity.end(), m.tets[c].begin(), m.tets[c].end());
    offsets.push_back(static_cast<int32_t>(connectivity.size()));
    types.push_back(kVtkTetra);
    regions.push_back(m.tet_regions[c]);
  }
  for (size_t c = 0; c < m.pyramids.size(); ++c) {
    connectivity.insert(connectivity.end(), m.pyramids[c].begin(), m.pyramids[c].end());
    offsets.push_back(static_cast<int32_t>(connectivity.size()));
    types.push_back(kVtkPyramid);
    regions.push_back(m.pyramid_regions[c]);
  }
  for (size_t c = 0; c < m.prisms.size(); ++c) {
    // VTK's wedge: (0,1,2)'s normal points away from (3,4,5), the mirror of this library's.
    const Prism& p = m.prisms[c];
    connectivity.insert(connectivity.end(), {p[0], p[2], p[1], p[3], p[5], p[4]});
    offsets.push_back(static_cast<int32_t>(connectivity.size()));
    types.push_back(kVtkWedge);
    regions.push_back(m.prism_regions[c]);
  }
  return WriteVtu(path, VtkGrid{m.positions, connectivity, offsets, types,
                                {VtkCellArray{"region", 1, regions}}});
}

absl::Status WriteMshVolume(const std::string& path, const VolumeMesh& m, bool binary) {
  GmshMesh gm;
  gm.nodes = m.positions;
  const std::set<int32_t> labels = Labels(m);
  int32_t max_label = 0;
  for (int32_t l : labels) max_label = std::max(max_label, l);
  std::map<int32_t, int> volume_entity;  // label -> entity tag
  int32_t next_tag = max_label + 1;
  for (int32_t l : labels) {
    const int entity = static_cast<int>(volume_entity.size()) + 1;
    volume_entity[l] = entity;
    const int physical = l >= 1 ? l : next_tag++;
    gm.entities.push_back({3, entity, physical, absl::StrFormat("region_%d", l)});
  }
  // Blocks per (label, type), cells in mesh order within each.
  std::map<std::tuple<int, int, int>, size_t> block_of;  // (dim, entity, type) -> block
  auto block = [&](int dim, int entity, int type, int nodes) -> std::vector<int32_t>& {
    auto [it, fresh] = block_of.emplace(std::make_tuple(dim, entity, type), gm.blocks.size());
    if (fresh) gm.blocks.push_back({dim, entity, type, nodes, {}});
    return gm.blocks[it->second].nodes;
  };
  for (size_t c = 0; c < m.tets.size(); ++c) {
    auto& b = block(3, volume_entity[m.tet_regions[c]], kGmshTetra, 4);
    b.insert(b.end(), m.tets[c].begin(), m.tets[c].end());
  }
  for (size_t c = 0; c < m.pyramids.size(); ++c) {
    auto& b = block(3, volume_entity[m.pyramid_regions[c]], kGmshPyramid, 5);
    b.insert(b.end(), m.pyramids[c].begin(), m.pyramids[c].end());
  }
  for (size_t c = 0; c < m.prisms.size(); ++c) {
    auto& b = block(3, volume_entity[m.prism_regions[c]], kGmshPrism, 6);
    b.insert(b.end(), m.prisms[c].begin(), m.prisms[c].end());
  }
  for (const auto& [pair, index] : PairIndex(m)) {
    gm.entities.push_back({2, index, index, LabelPairName({pair.first, pair.second})});
  }
  const auto pairs = PairIndex(m);
  for (size_t f = 0; f < m.face_triangles.size(); ++f) {
    const LabelPair& l = m.face_triangle_labels[f];
    auto& b = block(2, pairs.at({l[0], l[1]}), kGmshTriangle, 3);
    b.insert(b.end(), m.face_triangles[f].begin(), m.face_triangles[f].end());
  }
  for (size_t f = 0; f < m.face_quads.size(); ++f) {
    const LabelPair& l = m.face_quad_labels[f];
    auto& b = block(2, pairs.at({l[0], l[1]}), kGmshQuad, 4);
    b.insert(b.end(), m.face_quads[f].begin(), m.face_quads[f].end());
  }
  // Volumes first, then surfaces, as Gmsh lists them.
  std::stable_sort(gm.blocks.begin(), gm.blocks.end(),
                   [](const GmshElementBlock& a, const GmshElementBlock& b) { return a.entity_dim > b.entity_dim; });
  return WriteGmsh(path, gm, binary);
}

absl::Status WriteMedit(const std::string& path, const VolumeMesh& m) {
  const auto pairs = PairIndex(m);
  return WriteText(path, [&](OutputFile& out) {
    out.Text("MeshVersionFormatted 2\n# mmt volume mesh: cell reference = region label;\n");
    out.Text("# face reference = label pair index:\n");
    for (const auto& [pair, index] : pairs) {
      out.Text(absl::StrFormat("#   %d = %s\n", index, LabelPairName({pair.first, pair.second})));
    }
    out.Text(absl::StrFormat("Dimension 3\nVertices\n%d\n", m.num_vertices()));
    for (const Vec3& p : m.positions) {
      Coordinates(out, p, " ");
      out.Text(" 0\n");
    }
    auto section = [&](const char* name, const auto& cells, auto ref_of) {
      if (cells.empty()) return;
      out.Text(absl::StrFormat("%s\n%d\n", name, cells.size()));
      for (size_t c = 0; c < cells.size(); ++c) {
        Ids(out, cells[c], " ");
        out.Text(" ");
        out.Number(int64_t{ref_of(c)});
        out.Text("\n");
      }
    };
    section("Triangles", m.face_triangles, [&](size_t f) {
      return pairs.at({m.face_triangle_labels[f][0], m.face_triangle_labels[f][1]});
    });
    section("Quadrilaterals", m.face_quads, [&](size_t f) {
      return pairs.at({m.face_quad_labels[f][0], m.face_quad_labels[f][1]});
    });
    section("Tetrahedra", m.tets, [&](size_t c) { return m.tet_regions[c]; });
    section("Pyramids", m.pyramids, [&](size_t c) { return m.pyramid_regions[c]; });
    section("Prisms", m.prisms, [&](size_t c) { return m.prism_regions[c]; });
    out.Text("End\n");
  });
}

// Writes all `files` (path, writer) or none: on a failure removes those already written.
absl::Status WriteAll(const std::vector<std::pair<std::string, std::function<absl::Status()>>>& files) {
  std::vector<std::string> done;
  for (const auto& [path, write] : files) {
    if (absl::Status s = write(); !s.ok()) {
      std::error_code ec;
      for (const std::string& p : done) std::filesystem::remove(p, ec);
      return s;
    }
    done.push_back(path);
  }
  return absl::OkStatus();
}

absl::Status WriteTetGen(const std::string& path, const VolumeMesh& m) {
  const std::vector<std::string> files = VolumeFilesOfPath(path);
  const auto pairs = PairIndex(m);
  return WriteAll({
      {files[0],
       [&] {
         return WriteText(files[0], [&](OutputFile& out) {
           out.Text(absl::StrFormat("# mmt volume mesh nodes (mm)\n%d 3 0 0\n", m.num_vertices()));
           for (size_t v = 0; v < m.num_vertices(); ++v) {
             out.Number(static_cast<int64_t>(v + 1));
             out.Text(" ");
             Coordinates(out, m.positions[v], " ");
             out.Text("\n");
           }
         });
       }},
      {files[1],
       [&] {
         return WriteText(files[1], [&](OutputFile& out) {
           out.Text(absl::StrFormat("# mmt tetrahedra: region attribute = label\n%d 4 1\n", m.tets.size()));
           for (size_t c = 0; c < m.tets.size(); ++c) {
             out.Number(static_cast<int64_t>(c + 1));
             out.Text(" ");
             Ids(out, m.tets[c], " ");
             out.Text(" ");
             out.Number(int64_t{m.tet_regions[c]});
             out.Text("\n");
           }
         });
       }},
      {files[2],
       [&] {
         return WriteText(files[2], [&](OutputFile& out) {
           out.Text("# mmt faces between regions and on the boundary: marker = label pair index:\n");
           for (const auto& [pair, index] : pairs) {
             out.Text(absl::StrFormat("#   %d = %s\n", index, LabelPairName({pair.first, pair.second})));
           }
           out.Text(absl::StrFormat("%d 1\n", m.face_triangles.size()));
           for (size_t f = 0; f < m.face_triangles.size(); ++f) {
             out.Number(static_cast<int64_t>(f + 1));
             out.Text(" ");
             Ids(out, m.face_triangles[f], " ");
             out.Text(" ");
             out.Number(int64_t{pairs.at({m.face_triangle_labels[f][0], m.face_triangle_labels[f][1]})});
             out.Text("\n");
           }
         });
       }},
  });
}

absl::Status WriteMmc(const std::string& path, const VolumeMesh& m) {
  const std::vector<std::string> files = VolumeFilesOfPath(path);
  return WriteAll({
      {files[0],
       [&] {
         return WriteText(files[0], [&](OutputFile& out) {
           out.Text(absl::StrFormat("1\t%d\n", m.num_vertices()));
           for (size_t v = 0; v < m.num_vertices(); ++v) {
             out.Number(static_cast<int64_t>(v + 1));
             out.Text("\t");
             Coordinates(out, m.positions[v], "\t");
             out.Text("\n");
           }
         });
       }},
      {files[1],
       [&] {
         return WriteText(files[1], [&](OutputFile& out) {
           out.Text(absl::StrFormat("1\t%d\n", m.tets.size()));
           for (size_t c = 0; c < m.tets.size(); ++c) {
             out.Number(static_cast<int64_t>(c + 1));
             out.Text("\t");
             Ids(out, m.tets[c], "\t");
             out.Text("\t");
             out.Number(int64_t{m.tet_regions[c]});
             out.Text("\n");
           }
         });
       }},
  });
}

}  // namespace

absl::StatusOr<VolumeFormat> VolumeFormatOfPath(const std::string& path) {
  if (absl::StartsWith(path, kMmcPrefix)) {
    if (path.size() == sizeof(kMmcPrefix) - 1) {
      return absl::InvalidArgumentError("mmc: needs a prefix, e.g. mmc:mouse");
    }
    return VolumeFormat::kMmc;
  }
  if (absl::EndsWithIgnoreCase(path, ".vtu")) return VolumeFormat::kVtu;
  if (absl::EndsWithIgnoreCase(path, ".msh")) return VolumeFormat::kMsh;
  if (absl::EndsWithIgnoreCase(path, ".mesh")) return VolumeFormat::kMedit;
  if (absl::EndsWithIgnoreCase(path, ".node") || absl::EndsWithIgnoreCase(path, ".ele")) {
    return VolumeFormat::kTetGen;
  }
  return absl::InvalidArgumentError(absl::StrFormat(
      "cannot write volume '%s': unknown format (expected .vtu, .msh, .mesh, .node or .ele, or "
      "mmc:PREFIX)",
      path));
}

bool FormatNeedsTetrahedra(VolumeFormat format) {
  return format == VolumeFormat::kTetGen || format == VolumeFormat::kMmc;
}

std::vector<std::string> VolumeFilesOfPath(const std::string& path) {
  absl::StatusOr<VolumeFormat> format = VolumeFormatOfPath(path);
  if (!format.ok()) return {path};
  if (*format == VolumeFormat::kMmc) return {MmcFile(path, "node"), MmcFile(path, "elem")};
  if (*format == VolumeFormat::kTetGen) {
    const std::string base = path.substr(0, path.rfind('.'));
    return {base + ".node", base + ".ele", base + ".face"};
  }
  return {path};
}

absl::Status WriteVolumeMesh(const std::string& path, const VolumeMesh& mesh, bool binary) {
  absl::StatusOr<VolumeFormat> format = VolumeFormatOfPath(path);
  if (!format.ok()) return format.status();
  if (FormatNeedsTetrahedra(*format) && (!mesh.pyramids.empty() || !mesh.prisms.empty())) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot write '%s': the format holds tetrahedra only; mesh with --pure-tets", path));
  }
  switch (*format) {
    case VolumeFormat::kVtu:
      return WriteVtuVolume(path, mesh);
    case VolumeFormat::kMsh:
      return WriteMshVolume(path, mesh, binary);
    case VolumeFormat::kMedit:
      return WriteMedit(path, mesh);
    case VolumeFormat::kTetGen:
      return WriteTetGen(path, mesh);
    case VolumeFormat::kMmc:
      return WriteMmc(path, mesh);
  }
  return absl::InternalError("unreachable");
}

}  // namespace mmt
