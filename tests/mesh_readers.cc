#include "tests/mesh_readers.h"

#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>

#include "absl/strings/str_format.h"
#include "tests/test_support.h"

namespace mmt::testing {
namespace {

absl::Status Bad(const std::string& path, const std::string& why) {
  return absl::DataLossError(absl::StrFormat("%s: %s", path, why));
}

template <typename T>
T Load(const std::string& bytes, size_t at) {
  T v;
  std::memcpy(&v, bytes.data() + at, sizeof(T));
  return v;
}

template <typename T>
T LoadBig(const std::string& bytes, size_t at) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, bytes.data() + at, sizeof(T));
  for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

std::string Attribute(const std::string& tag, const std::string& name) {
  const std::regex re(name + "=\"([^\"]*)\"");
  std::smatch m;
  if (std::regex_search(tag, m, re)) return m[1];
  return "";
}

}  // namespace

absl::StatusOr<ReadMesh> ReadVtuFile(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  const size_t appended = b.find("<AppendedData encoding=\"raw\">");
  if (appended == std::string::npos) return Bad(path, "no raw appended data");
  const size_t data = b.find('_', appended) + 1;
  const std::string header = b.substr(0, appended);
  if (header.find("header_type=\"UInt64\"") == std::string::npos) return Bad(path, "header type");
  const size_t piece = header.find("<Piece");
  const std::string piece_tag = header.substr(piece, header.find('>', piece) - piece);
  const int64_t np = std::stoll(Attribute(piece_tag, "NumberOfPoints"));
  const int64_t nc = std::stoll(Attribute(piece_tag, "NumberOfCells"));
  ReadMesh m;
  std::map<std::string, std::pair<std::string, std::string>> arrays;  // name -> (type, block)
  std::vector<int32_t> connectivity, offsets;
  for (size_t at = header.find("<DataArray"); at != std::string::npos;
       at = header.find("<DataArray", at + 1)) {
    const std::string tag = header.substr(at, header.find('>', at) - at);
    const std::string name = Attribute(tag, "Name"), type = Attribute(tag, "type");
    const size_t offset = std::stoull(Attribute(tag, "offset"));
    const uint64_t bytes = Load<uint64_t>(b, data + offset);
    const std::string block = b.substr(data + offset + 8, bytes);
    if (name == "Points") {
      if (type != "Float64" || static_cast<int64_t>(bytes) != np * 24) return Bad(path, "points");
      m.points.resize(np);
      std::memcpy(m.points.data(), block.data(), bytes);
    } else if (name == "connectivity" || name == "offsets" || type == "Int32") {
      if (type != "Int32") return Bad(path, name + " is not Int32");
      std::vector<int32_t> v(bytes / 4);
      std::memcpy(v.data(), block.data(), bytes);
      if (name == "connectivity") {
        connectivity = v;
      } else if (name == "offsets") {
        offsets = v;
      } else {
        m.cell_data[name] = v;
      }
    } else if (name == "types") {
      for (char c : block) m.cell_types.push_back(static_cast<uint8_t>(c));
    }
  }
  if (static_cast<int64_t>(offsets.size()) != nc || static_cast<int64_t>(m.cell_types.size()) != nc) {
    return Bad(path, "cell count");
  }
  int32_t begin = 0;
  for (int32_t end : offsets) {
    m.cells.emplace_back(connectivity.begin() + begin, connectivity.begin() + end);
    begin = end;
  }
  return m;
}

absl::StatusOr<ReadMesh> ReadLegacyVtkFile(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  ReadMesh m;
  auto line_after = [&](const std::string& key, size_t from) {
    const size_t at = b.find(key, from);
    return at;
  };
  size_t at = line_after("POINTS ", 0);
  if (at == std::string::npos || b.compare(0, 23, "# vtk DataFile Version ") != 0) {
    return Bad(path, "not legacy vtk");
  }
  std::istringstream h(b.substr(at, 64));
  std::string word, type;
  int64_t np;
  h >> word >> np >> type;
  size_t p = b.find('\n', at) + 1;
  for (int64_t i = 0; i < np; ++i, p += 24) {
    m.points.push_back({LoadBig<double>(b, p), LoadBig<double>(b, p + 8), LoadBig<double>(b, p + 16)});
  }
  at = line_after("CELLS ", p);
  std::istringstream hc(b.substr(at, 64));
  int64_t nc, total;
  hc >> word >> nc >> total;
  p = b.find('\n', at) + 1;
  for (int64_t c = 0; c < nc; ++c) {
    const int32_t n = LoadBig<int32_t>(b, p);
    p += 4;
    std::vector<int32_t> cell;
    for (int32_t k = 0; k < n; ++k, p += 4) cell.push_back(LoadBig<int32_t>(b, p));
    m.cells.push_back(cell);
  }
  at = line_after("CELL_TYPES ", p);
  p = b.find('\n', at) + 1;
  for (int64_t c = 0; c < nc; ++c, p += 4) m.cell_types.push_back(LoadBig<int32_t>(b, p));
  at = line_after("FIELD FieldData ", p);
  std::istringstream hf(b.substr(at, 64));
  int narrays;
  hf >> word >> word >> narrays;
  p = b.find('\n', at) + 1;
  for (int a = 0; a < narrays; ++a) {
    const size_t eol = b.find('\n', p);
    std::istringstream ha(b.substr(p, eol - p));
    std::string name;
    int comps;
    int64_t tuples;
    ha >> name >> comps >> tuples >> type;
    p = eol + 1;
    std::vector<int32_t> v;
    for (int64_t i = 0; i < comps * tuples; ++i, p += 4) v.push_back(LoadBig<int32_t>(b, p));
    m.cell_data[name] = v;
    p = b.find('\n', p) + 1;
  }
  return m;
}

absl::StatusOr<ReadMesh> ReadPlyFile(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  const size_t end = b.find("end_header\n");
  if (b.compare(0, 4, "ply\n") != 0 || end == std::string::npos) return Bad(path, "not ply");
  std::istringstream h(b.substr(0, end));
  std::string line;
  int64_t nv = 0, nf = 0;
  std::vector<std::string> face_props;
  bool in_face = false;
  while (std::getline(h, line)) {
    std::istringstream l(line);
    std::string w;
    l >> w;
    if (w == "format" && line.find("binary_little_endian") == std::string::npos) {
      return Bad(path, "not binary little-endian");
    }
    if (w == "element") {
      std::string name;
      int64_t n;
      l >> name >> n;
      in_face = name == "face";
      (name == "vertex" ? nv : nf) = n;
    }
    if (w == "property" && in_face) {
      std::string t, a, bb, name;
      l >> t;
      if (t == "list") {
        l >> a >> bb >> name;
        if (a != "uchar" || bb != "int") return Bad(path, "face list type");
      } else {
        l >> name;
        if (t != "int") return Bad(path, "face property type");
        face_props.push_back(name);
      }
    }
  }
  ReadMesh m;
  size_t p = end + 11;
  for (int64_t v = 0; v < nv; ++v, p += 24) {
    m.points.push_back({Load<double>(b, p), Load<double>(b, p + 8), Load<double>(b, p + 16)});
  }
  for (int64_t f = 0; f < nf; ++f) {
    const int n = static_cast<uint8_t>(b[p++]);
    std::vector<int32_t> cell;
    for (int k = 0; k < n; ++k, p += 4) cell.push_back(Load<int32_t>(b, p));
    m.cells.push_back(cell);
    m.cell_types.push_back(n);
    for (const std::string& name : face_props) {
      m.cell_data[name].push_back(Load<int32_t>(b, p));
      p += 4;
    }
  }
  if (p != b.size()) return Bad(path, "trailing bytes");
  return m;
}

absl::StatusOr<ReadMesh> ReadMshFile(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  if (b.compare(0, 12, "$MeshFormat\n") != 0) return Bad(path, "not msh");
  std::istringstream fmt(b.substr(12, 32));
  std::string version;
  int binary, dsize;
  fmt >> version >> binary >> dsize;
  if (version != "4.1" || dsize != 8) return Bad(path, "not msh 4.1");
  ReadMesh m;
  // Physical names (ASCII in both encodings).
  size_t at = b.find("$PhysicalNames\n");
  if (at != std::string::npos) {
    std::istringstream s(b.substr(at + 15, b.find("$EndPhysicalNames") - at - 15));
    int n;
    s >> n;
    for (int i = 0; i < n; ++i) {
      int dim, tag;
      std::string name;
      s >> dim >> tag >> name;
      m.physical_names[{dim, tag}] = name.substr(1, name.size() - 2);
    }
  }
  // Entities: physical tag of each (dim, tag).
  std::map<std::pair<int, int>, int> physical_of;
  at = b.find("$Entities\n") + 10;
  if (binary) {
    size_t p = at;
    uint64_t counts[4];
    for (auto& c : counts) {
      c = Load<uint64_t>(b, p);
      p += 8;
    }
    for (int dim = 0; dim < 4; ++dim) {
      for (uint64_t e = 0; e < counts[dim]; ++e) {
        const int tag = Load<int32_t>(b, p);
        p += 4 + (dim == 0 ? 24 : 48);
        const uint64_t nphys = Load<uint64_t>(b, p);
        p += 8;
        if (nphys > 0) physical_of[{dim, tag}] = Load<int32_t>(b, p);
        p += 4 * nphys;
        if (dim > 0) {
          const uint64_t nb = Load<uint64_t>(b, p);
          p += 8 + 4 * nb;
        }
      }
    }
  } else {
    std::istringstream s(b.substr(at, b.find("$EndEntities") - at));
    size_t counts[4];
    for (auto& c : counts) s >> c;
    for (int dim = 0; dim < 4; ++dim) {
      for (size_t e = 0; e < counts[dim]; ++e) {
        int tag;
        double box[6];
        size_t nphys;
        s >> tag;
        for (int k = 0; k < (dim == 0 ? 3 : 6); ++k) s >> box[k];
        s >> nphys;
        for (size_t k = 0; k < nphys; ++k) {
          int ph;
          s >> ph;
          if (k == 0) physical_of[{dim, tag}] = ph;
        }
        if (dim > 0) {
          size_t nb;
          s >> nb;
          for (size_t k = 0; k < nb; ++k) s >> tag;
        }
      }
    }
  }
  // Nodes: tags must be 1..N in order (mmt writes them so).
  at = b.find("$Nodes\n") + 7;
  std::map<uint64_t, int32_t> index;
  auto add_nodes = [&](const std::vector<uint64_t>& tags, const std::vector<Vec3>& xyz) {
    for (size_t i = 0; i < tags.size(); ++i) {
      index[tags[i]] = static_cast<int32_t>(m.points.size());
      m.points.push_back(xyz[i]);
    }
  };
  const size_t elements_at = b.find("$Elements\n") + 10;
  if (binary) {
    size_t p = at;
    const uint64_t blocks = Load<uint64_t>(b, p);
    p += 32;
    for (uint64_t k = 0; k < blocks; ++k) {
      p += 12;
      const uint64_t n = Load<uint64_t>(b, p);
      p += 8;
      std::vector<uint64_t> tags(n);
      std::vector<Vec3> xyz(n);
      for (auto& t : tags) {
        t = Load<uint64_t>(b, p);
        p += 8;
      }
      for (auto& x : xyz) {
        x = {Load<double>(b, p), Load<double>(b, p + 8), Load<double>(b, p + 16)};
        p += 24;
      }
      add_nodes(tags, xyz);
    }
    p = elements_at;
    const uint64_t eblocks = Load<uint64_t>(b, p);
    p += 32;
    for (uint64_t k = 0; k < eblocks; ++k) {
      const int dim = Load<int32_t>(b, p), tag = Load<int32_t>(b, p + 4), type = Load<int32_t>(b, p + 8);
      const uint64_t n = Load<uint64_t>(b, p + 12);
      p += 20;
      const int nodes = type == 2 ? 3 : type == 3 ? 4 : type == 4 ? 4 : type == 6 ? 6 : type == 7 ? 5 : 0;
      for (uint64_t e = 0; e < n; ++e) {
        p += 8;
        std::vector<int32_t> cell;
        for (int q = 0; q < nodes; ++q, p += 8) cell.push_back(index[Load<uint64_t>(b, p)]);
        m.cells.push_back(cell);
        m.cell_types.push_back(type);
        m.physical.push_back(physical_of[{dim, tag}]);
      }
    }
  } else {
    std::istringstream s(b.substr(at, b.find("$EndNodes") - at));
    size_t blocks, total, lo, hi;
    s >> blocks >> total >> lo >> hi;
    for (size_t k = 0; k < blocks; ++k) {
      int dim, tag, param;
      size_t n;
      s >> dim >> tag >> param >> n;
      std::vector<uint64_t> tags(n);
      std::vector<Vec3> xyz(n);
      for (auto& t : tags) s >> t;
      for (auto& x : xyz) s >> x[0] >> x[1] >> x[2];
      add_nodes(tags, xyz);
    }
    std::istringstream e(b.substr(elements_at, b.find("$EndElements") - elements_at));
    e >> blocks >> total >> lo >> hi;
    for (size_t k = 0; k < blocks; ++k) {
      int dim, tag, type;
      size_t n;
      e >> dim >> tag >> type >> n;
      const int nodes = type == 2 ? 3 : type == 3 ? 4 : type == 4 ? 4 : type == 6 ? 6 : type == 7 ? 5 : 0;
      for (size_t q = 0; q < n; ++q) {
        uint64_t etag, node;
        e >> etag;
        std::vector<int32_t> cell;
        for (int r = 0; r < nodes; ++r) {
          e >> node;
          cell.push_back(index[node]);
        }
        m.cells.push_back(cell);
        m.cell_types.push_back(type);
        m.physical.push_back(physical_of[{dim, tag}]);
      }
    }
  }
  return m;
}

absl::StatusOr<ReadMesh> ReadStlFile(const std::string& path) {
  const std::string b = ReadFileBytes(path);
  if (b.size() < 84) return Bad(path, "too short");
  const uint32_t n = Load<uint32_t>(b, 80);
  if (b.size() != 84 + 50 * size_t{n}) return Bad(path, "size does not match triangle count");
  ReadMesh m;
  std::map<std::array<float, 3>, int32_t> index;
  for (uint32_t t = 0; t < n; ++t) {
    std::vector<int32_t> cell;
    for (int v = 0; v < 3; ++v) {
      const size_t p = 84 + 50 * size_t{t} + 12 + 12 * v;
      const std::array<float, 3> x = {Load<float>(b, p), Load<float>(b, p + 4), Load<float>(b, p + 8)};
      auto [it, fresh] = index.emplace(x, static_cast<int32_t>(m.points.size()));
      if (fresh) m.points.push_back({x[0], x[1], x[2]});
      cell.push_back(it->second);
    }
    m.cells.push_back(cell);
    m.cell_types.push_back(3);
  }
  return m;
}

absl::StatusOr<ReadMesh> ReadObjFile(const std::string& path) {
  std::istringstream in(ReadFileBytes(path));
  ReadMesh m;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string w;
    l >> w;
    if (w == "v") {
      Vec3 p;
      l >> p[0] >> p[1] >> p[2];
      m.points.push_back(p);
    } else if (w == "f") {
      std::vector<int32_t> cell;
      int32_t v;
      while (l >> v) cell.push_back(v - 1);
      m.cells.push_back(cell);
      m.cell_types.push_back(static_cast<int>(cell.size()));
    }
  }
  return m;
}

absl::StatusOr<ReadMesh> ReadOffFile(const std::string& path) {
  std::istringstream in(ReadFileBytes(path));
  std::string magic;
  in >> magic;
  if (magic != "OFF") return Bad(path, "not OFF");
  size_t nv, nf, ne;
  in >> nv >> nf >> ne;
  ReadMesh m;
  m.points.resize(nv);
  for (Vec3& p : m.points) in >> p[0] >> p[1] >> p[2];
  for (size_t f = 0; f < nf; ++f) {
    int n;
    in >> n;
    std::vector<int32_t> cell(n);
    for (int32_t& v : cell) in >> v;
    m.cells.push_back(cell);
    m.cell_types.push_back(n);
  }
  if (!in) return Bad(path, "truncated");
  return m;
}

namespace {

// Text with '#' comments removed.
std::string WithoutComments(const std::string& text) {
  std::string out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out += line.substr(0, line.find('#')) + "\n";
  return out;
}

}  // namespace

absl::StatusOr<ReadMesh> ReadMeditFile(const std::string& path) {
  std::istringstream in(WithoutComments(ReadFileBytes(path)));
  ReadMesh m;
  std::string word;
  in >> word;
  if (word != "MeshVersionFormatted") return Bad(path, "not Medit");
  int version;
  in >> version;
  while (in >> word && word != "End") {
    if (word == "Dimension") {
      int d;
      in >> d;
      if (d != 3) return Bad(path, "not 3-D");
      continue;
    }
    size_t n;
    in >> n;
    if (word == "Vertices") {
      for (size_t v = 0; v < n; ++v) {
        Vec3 p;
        int ref;
        in >> p[0] >> p[1] >> p[2] >> ref;
        m.points.push_back(p);
      }
      continue;
    }
    const int k = word == "Triangles" ? 3 : word == "Quadrilaterals" ? 4 : word == "Tetrahedra" ? 4
                  : word == "Pyramids" ? 5 : word == "Prisms" ? 6 : 0;
    if (k == 0) return Bad(path, "unknown section " + word);
    const int type = word == "Triangles" ? 3 : word == "Quadrilaterals" ? 40 : word == "Tetrahedra" ? 4
                     : word == "Pyramids" ? 5 : 6;  // 40: quad, to tell it from a tetrahedron
    for (size_t c = 0; c < n; ++c) {
      std::vector<int32_t> cell(k);
      for (int32_t& v : cell) {
        in >> v;
        --v;
      }
      int32_t ref;
      in >> ref;
      m.cells.push_back(cell);
      m.cell_types.push_back(type);
      m.cell_data["ref"].push_back(ref);
    }
  }
  if (word != "End" || !in) return Bad(path, "truncated");
  return m;
}

absl::StatusOr<ReadMesh> ReadTetGenFiles(const std::string& node_path, const std::string& ele_path) {
  ReadMesh m;
  std::istringstream nodes(WithoutComments(ReadFileBytes(node_path)));
  size_t n;
  int dim, attrs, markers;
  nodes >> n >> dim >> attrs >> markers;
  if (dim != 3 || attrs != 0 || markers != 0) return Bad(node_path, "header");
  for (size_t v = 0; v < n; ++v) {
    size_t id;
    Vec3 p;
    nodes >> id >> p[0] >> p[1] >> p[2];
    if (id != v + 1) return Bad(node_path, "nodes are not numbered 1..n");
    m.points.push_back(p);
  }
  std::istringstream ele(WithoutComments(ReadFileBytes(ele_path)));
  int per, region_attr;
  ele >> n >> per >> region_attr;
  if (per != 4 || region_attr != 1) return Bad(ele_path, "header");
  for (size_t c = 0; c < n; ++c) {
    size_t id;
    std::vector<int32_t> cell(4);
    int32_t region;
    ele >> id;
    for (int32_t& v : cell) {
      ele >> v;
      --v;
    }
    ele >> region;
    m.cells.push_back(cell);
    m.cell_types.push_back(4);
    m.cell_data["ref"].push_back(region);
  }
  if (!nodes || !ele) return Bad(ele_path, "truncated");
  return m;
}

absl::StatusOr<ReadMesh> ReadTetGenFaces(const std::string& face_path) {
  ReadMesh m;
  std::istringstream in(WithoutComments(ReadFileBytes(face_path)));
  size_t n;
  int markers;
  in >> n >> markers;
  if (markers != 1) return Bad(face_path, "header");
  for (size_t f = 0; f < n; ++f) {
    size_t id;
    std::vector<int32_t> cell(3);
    int32_t marker;
    in >> id;
    for (int32_t& v : cell) {
      in >> v;
      --v;
    }
    in >> marker;
    m.cells.push_back(cell);
    m.cell_types.push_back(3);
    m.cell_data["ref"].push_back(marker);
  }
  if (!in) return Bad(face_path, "truncated");
  return m;
}

absl::StatusOr<ReadMesh> ReadMmcFiles(const std::string& node_path, const std::string& elem_path) {
  ReadMesh m;
  std::istringstream nodes(ReadFileBytes(node_path));
  int one;
  size_t n;
  nodes >> one >> n;
  if (one != 1) return Bad(node_path, "header");
  for (size_t v = 0; v < n; ++v) {
    size_t id;
    Vec3 p;
    nodes >> id >> p[0] >> p[1] >> p[2];
    if (id != v + 1) return Bad(node_path, "nodes are not numbered 1..n");
    m.points.push_back(p);
  }
  std::istringstream elem(ReadFileBytes(elem_path));
  elem >> one >> n;
  if (one != 1) return Bad(elem_path, "header");
  for (size_t c = 0; c < n; ++c) {
    size_t id;
    std::vector<int32_t> cell(4);
    int32_t label;
    elem >> id;
    for (int32_t& v : cell) {
      elem >> v;
      --v;
    }
    elem >> label;
    m.cells.push_back(cell);
    m.cell_types.push_back(4);
    m.cell_data["ref"].push_back(label);
  }
  if (!nodes || !elem) return Bad(elem_path, "truncated");
  return m;
}

}  // namespace mmt::testing
