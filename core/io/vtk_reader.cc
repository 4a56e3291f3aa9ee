#include "core/io/vtk_reader.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <string_view>
#include <type_traits>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/io/vtk_writer.h"

namespace mmt {
namespace {

// The value of attribute `name` in tag text `tag`, or "".
std::string Attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const size_t at = tag.find(key);
  if (at == std::string::npos) return "";
  const size_t begin = at + key.size();
  const size_t end = tag.find('"', begin);
  return end == std::string::npos ? "" : tag.substr(begin, end - begin);
}

struct ArrayRef {
  std::string type, name;
  int components = 1;
  uint64_t offset = 0;
};

size_t TypeSize(const std::string& type) {
  if (type == "Float64" || type == "Int64" || type == "UInt64") return 8;
  if (type == "Float32" || type == "Int32" || type == "UInt32") return 4;
  if (type == "Int16" || type == "UInt16") return 2;
  if (type == "Int8" || type == "UInt8") return 1;
  return 0;
}

enum class Type { kF64, kF32, kI64, kU64, kI32, kU32, kI16, kU16, kI8, kU8, kBad };
Type TypeOf(const std::string& t) {
  if (t == "Float64") return Type::kF64;
  if (t == "Float32") return Type::kF32;
  if (t == "Int64") return Type::kI64;
  if (t == "UInt64") return Type::kU64;
  if (t == "Int32") return Type::kI32;
  if (t == "UInt32") return Type::kU32;
  if (t == "Int16") return Type::kI16;
  if (t == "UInt16") return Type::kU16;
  if (t == "Int8") return Type::kI8;
  if (t == "UInt8") return Type::kU8;
  return Type::kBad;
}

// n values of a little-endian array of `type` (this machine is little-endian, as the writer).
template <typename T>
void Convert(const char* data, Type type, size_t n, T* out) {
  auto copy = [&](auto v) {
    using V = decltype(v);
    if constexpr (std::is_same_v<V, T>) {
      std::memcpy(out, data, n * sizeof(T));
    } else {
      for (size_t i = 0; i < n; ++i) {
        std::memcpy(&v, data + i * sizeof(V), sizeof(V));
        out[i] = static_cast<T>(v);
      }
    }
  };
  switch (type) {
    case Type::kF64:
      return copy(double{});
    case Type::kF32:
      return copy(float{});
    case Type::kI64:
      return copy(int64_t{});
    case Type::kU64:
      return copy(uint64_t{});
    case Type::kI32:
      return copy(int32_t{});
    case Type::kU32:
      return copy(uint32_t{});
    case Type::kI16:
      return copy(int16_t{});
    case Type::kU16:
      return copy(uint16_t{});
    case Type::kI8:
      return copy(int8_t{});
    default:
      return copy(uint8_t{});
  }
}

// A file mapped read-only for as long as this lives.
class MappedFile {
 public:
  MappedFile() = default;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile() {
    if (data_ != nullptr) munmap(data_, size_);
  }
  absl::Status Open(const std::string& path) {
    const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return absl::NotFoundError(absl::StrFormat("cannot open '%s'", path));
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      close(fd);
      return absl::InvalidArgumentError(absl::StrFormat("'%s' is not a regular file", path));
    }
    size_ = static_cast<size_t>(st.st_size);
    if (size_ > 0) {
      void* p = mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
      if (p == MAP_FAILED) {
        close(fd);
        return absl::DataLossError(absl::StrFormat("cannot read '%s'", path));
      }
      data_ = p;
    }
    close(fd);
    return absl::OkStatus();
  }
  std::string_view view() const {
    return data_ == nullptr ? std::string_view()
                            : std::string_view(static_cast<const char*>(data_), size_);
  }

 private:
  void* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace

absl::StatusOr<VtuGrid> ReadVtu(const std::string& path) {
  // Mapped, not read: no copy of the (large) file in memory.
  MappedFile mapped;
  if (absl::Status s = mapped.Open(path); !s.ok()) return s;
  const std::string_view file = mapped.view();
  const auto bad = [&](const std::string& why) {
    return absl::InvalidArgumentError(
        absl::StrFormat("'%s' is not a VTU file mmt reads: %s", path, why));
  };
  const size_t appended = file.find("<AppendedData");
  if (file.find("<VTKFile") == std::string::npos || appended == std::string::npos) {
    return bad("expected a VTKFile with appended data");
  }
  const std::string header(file.substr(0, appended));
  const size_t vtk_end = header.find('>', header.find("<VTKFile"));
  const std::string vtk_tag = header.substr(header.find("<VTKFile"), vtk_end);
  if (Attribute(vtk_tag, "type") != "UnstructuredGrid") return bad("not an UnstructuredGrid");
  if (Attribute(vtk_tag, "byte_order") != "LittleEndian") return bad("not little-endian");
  if (Attribute(vtk_tag, "header_type") != "UInt64") return bad("header_type is not UInt64");
  if (!absl::StrContains(vtk_tag, "compressor=\"\"") && absl::StrContains(vtk_tag, "compressor")) {
    return bad("compressed data");
  }
  const size_t appended_end = file.find('>', appended);
  const std::string appended_tag(file.substr(appended, appended_end - appended));
  if (Attribute(appended_tag, "encoding") != "raw") return bad("appended data is not raw");
  const size_t underscore = file.find('_', appended_end);
  if (underscore == std::string::npos) return bad("no appended data");
  const size_t data_begin = underscore + 1;

  int64_t points = -1, cells = -1;
  {
    const size_t piece = header.find("<Piece");
    if (piece == std::string::npos || header.find("<Piece", piece + 1) != std::string::npos) {
      return bad("expected exactly one Piece");
    }
    const std::string tag = header.substr(piece, header.find('>', piece) - piece);
    if (!absl::SimpleAtoi(Attribute(tag, "NumberOfPoints"), &points) ||
        !absl::SimpleAtoi(Attribute(tag, "NumberOfCells"), &cells) || points < 0 || cells < 0) {
      return bad("bad NumberOfPoints or NumberOfCells");
    }
  }
  VtuGrid grid;
  const size_t cell_data = header.find("<CellData");
  for (size_t at = header.find("<DataArray"); at != std::string::npos;
       at = header.find("<DataArray", at + 1)) {
    const std::string tag = header.substr(at, header.find('>', at) - at);
    ArrayRef a;
    a.type = Attribute(tag, "type");
    a.name = Attribute(tag, "Name");
    if (Attribute(tag, "format") != "appended") {
      return bad(absl::StrFormat("array '%s' is not in appended format", a.name));
    }
    const std::string comps = Attribute(tag, "NumberOfComponents");
    if (!comps.empty() && (!absl::SimpleAtoi(comps, &a.components) || a.components < 1)) {
      return bad(absl::StrFormat("array '%s' has a bad NumberOfComponents", a.name));
    }
    if (!absl::SimpleAtoi(Attribute(tag, "offset"), &a.offset) || TypeSize(a.type) == 0) {
      return bad(absl::StrFormat("array '%s' has a bad type or offset", a.name));
    }
    if (data_begin + a.offset + 8 > file.size()) return bad("array offset beyond the file");
    uint64_t bytes = 0;
    std::memcpy(&bytes, file.data() + data_begin + a.offset, 8);
    if (bytes > file.size() - data_begin - a.offset - 8) return bad("array beyond the file");
    const char* data = file.data() + data_begin + a.offset + 8;
    const size_t n = bytes / TypeSize(a.type);
    const bool in_cell_data = cell_data != std::string::npos && at > cell_data;
    if (a.name == "Points" && !in_cell_data) {
      if (a.components != 3 || n != static_cast<size_t>(3 * points)) return bad("bad Points");
      grid.points.resize(points);
      Convert(data, TypeOf(a.type), n, grid.points.data()->data());
    } else if ((a.name == "connectivity" || a.name == "offsets") && !in_cell_data) {
      std::vector<int32_t>& out = a.name == "connectivity" ? grid.connectivity : grid.offsets;
      out.resize(n);
      Convert(data, TypeOf(a.type), n, out.data());
    } else if (a.name == "types" && !in_cell_data) {
      grid.types.resize(n);
      Convert(data, TypeOf(a.type), n, grid.types.data());
    } else if (in_cell_data) {
      if (n != static_cast<size_t>(cells) * a.components) {
        return bad(absl::StrFormat("cell array '%s' has %d values for %d cells", a.name, n, cells));
      }
      VtuCellArray c{a.name, a.components, std::vector<int32_t>(n)};
      Convert(data, TypeOf(a.type), n, c.values.data());
      grid.cell_data.push_back(std::move(c));
    }
  }
  if (grid.points.size() != static_cast<size_t>(points)) return bad("no Points");
  if (grid.offsets.size() != static_cast<size_t>(cells) ||
      grid.types.size() != static_cast<size_t>(cells)) {
    return bad("offsets or types do not match NumberOfCells");
  }
  int32_t previous = 0;
  for (int32_t end : grid.offsets) {
    if (end < previous || static_cast<size_t>(end) > grid.connectivity.size()) {
      return bad("offsets are not increasing within the connectivity");
    }
    previous = end;
  }
  for (int32_t v : grid.connectivity) {
    if (v < 0 || v >= points) return bad("a cell uses a point that does not exist");
  }
  return grid;
}

absl::StatusOr<VtuGrid> ReadLegacyVtk(const std::string& path) {
  MappedFile mapped;
  if (absl::Status s = mapped.Open(path); !s.ok()) return s;
  const std::string_view file = mapped.view();
  const auto bad = [&](const std::string& why) {
    return absl::InvalidArgumentError(
        absl::StrFormat("'%s' is not a legacy VTK file mmt reads: %s", path, why));
  };
  size_t at = 0;
  // The next non-empty text line.
  const auto line = [&]() -> std::string {
    while (at < file.size() && file[at] == '\n') ++at;
    const size_t end = std::min(file.find('\n', at), file.size());
    std::string l(file.substr(at, end - at));
    at = end < file.size() ? end + 1 : end;
    return l;
  };
  // `count` big-endian values of type V, as T.
  const auto big = [&]<typename V, typename T>(int64_t count, std::vector<T>* out) -> bool {
    if (count < 0 || static_cast<uint64_t>(count) > (file.size() - at) / sizeof(V)) return false;
    out->resize(count);
    for (int64_t i = 0; i < count; ++i) {
      unsigned char b[sizeof(V)];
      std::memcpy(b, file.data() + at + i * sizeof(V), sizeof(V));
      std::reverse(b, b + sizeof(V));
      V v;
      std::memcpy(&v, b, sizeof(V));
      (*out)[i] = static_cast<T>(v);
    }
    at += count * sizeof(V);
    return true;
  };
  if (!absl::StartsWith(line(), "# vtk DataFile")) return bad("no '# vtk DataFile' header");
  line();  // title
  if (line() != "BINARY") return bad("not BINARY");
  if (line() != "DATASET UNSTRUCTURED_GRID") return bad("not an UNSTRUCTURED_GRID");
  std::vector<std::string> words = absl::StrSplit(line(), ' ');
  int64_t points = 0, cells = 0, total = 0;
  if (words.size() != 3 || words[0] != "POINTS" || !absl::SimpleAtoi(words[1], &points) ||
      words[2] != "double") {
    return bad("expected POINTS n double");
  }
  VtuGrid grid;
  std::vector<double> xyz;
  if (!big.operator()<double>(3 * points, &xyz)) return bad("points beyond the file");
  grid.points.resize(points);
  std::memcpy(grid.points.data(), xyz.data(), xyz.size() * sizeof(double));
  words = absl::StrSplit(line(), ' ');
  if (words.size() != 3 || words[0] != "CELLS" || !absl::SimpleAtoi(words[1], &cells) ||
      !absl::SimpleAtoi(words[2], &total) || cells < 0 || total < cells) {
    return bad("expected CELLS n size");
  }
  std::vector<int32_t> list;
  if (!big.operator()<int32_t>(total, &list)) return bad("cells beyond the file");
  for (int64_t i = 0, c = 0; c < cells; ++c) {
    const int32_t n = list[i];
    if (n < 0 || i + 1 + n > total) return bad("a cell runs past the list");
    grid.connectivity.insert(grid.connectivity.end(), list.begin() + i + 1,
                             list.begin() + i + 1 + n);
    grid.offsets.push_back(static_cast<int32_t>(grid.connectivity.size()));
    i += 1 + n;
  }
  words = absl::StrSplit(line(), ' ');
  int64_t n = 0;
  if (words.size() != 2 || words[0] != "CELL_TYPES" || !absl::SimpleAtoi(words[1], &n) ||
      n != cells) {
    return bad("expected CELL_TYPES n");
  }
  if (!big.operator()<int32_t>(cells, &grid.types)) return bad("cell types beyond the file");
  words = absl::StrSplit(line(), ' ');
  if (words.size() == 2 && words[0] == "CELL_DATA") {
    words = absl::StrSplit(line(), ' ');
    int64_t arrays = 0;
    if (words.size() != 3 || words[0] != "FIELD" || !absl::SimpleAtoi(words[2], &arrays)) {
      return bad("expected FIELD FieldData n");
    }
    for (int64_t k = 0; k < arrays; ++k) {
      words = absl::StrSplit(line(), ' ');
      VtuCellArray a;
      int64_t tuples = 0;
      if (words.size() != 4 || !absl::SimpleAtoi(words[1], &a.components) ||
          !absl::SimpleAtoi(words[2], &tuples) || words[3] != "int" || tuples != cells ||
          a.components < 1) {
        return bad("expected a field array NAME COMPONENTS CELLS int");
      }
      a.name = words[0];
      if (!big.operator()<int32_t>(tuples * a.components, &a.values)) {
        return bad("field array beyond the file");
      }
      grid.cell_data.push_back(std::move(a));
    }
  }
  for (int32_t v : grid.connectivity) {
    if (v < 0 || v >= points) return bad("a cell uses a point that does not exist");
  }
  return grid;
}

absl::StatusOr<MeshFile> ReadMeshFile(const std::string& path) {
  const bool legacy = absl::EndsWithIgnoreCase(path, ".vtk");
  if (!legacy && !absl::EndsWithIgnoreCase(path, ".vtu")) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot read '%s': mmt reads back its .vtu and .vtk meshes", path));
  }
  absl::StatusOr<VtuGrid> grid = legacy ? ReadLegacyVtk(path) : ReadVtu(path);
  if (!grid.ok()) return grid.status();
  const auto array = [&](const char* name, int components) -> const VtuCellArray* {
    for (const VtuCellArray& a : grid->cell_data) {
      if (a.name == name && a.components == components) return &a;
    }
    return nullptr;
  };
  const auto bad = [&](const std::string& why) {
    return absl::InvalidArgumentError(
        absl::StrFormat("'%s' is not a mesh mmt wrote: %s", path, why));
  };
  MeshFile out;
  const size_t cells = grid->types.size();
  if (const VtuCellArray* labels = array("labels", 2); labels != nullptr) {
    InterfaceMesh m;
    m.positions.assign(grid->points.begin(), grid->points.end());
    m.triangles.reserve(cells);
    m.labels.reserve(cells);
    for (size_t c = 0; c < cells; ++c) {
      const int32_t begin = c == 0 ? 0 : grid->offsets[c - 1];
      if (grid->types[c] != kVtkTriangle || grid->offsets[c] - begin != 3) {
        return bad("an interface mesh of triangles only was expected");
      }
      const int32_t* v = grid->connectivity.data() + begin;
      m.triangles.push_back({v[0], v[1], v[2]});
      m.labels.push_back({labels->values[2 * c], labels->values[2 * c + 1]});
    }
    out.surface = std::move(m);
    return out;
  }
  const VtuCellArray* region = array("region", 1);
  if (region == nullptr) return bad("no cell array 'labels' (surface) or 'region' (volume)");
  VolumeMesh m;
  m.positions.assign(grid->points.begin(), grid->points.end());
  for (size_t c = 0; c < cells; ++c) {
    const int32_t begin = c == 0 ? 0 : grid->offsets[c - 1];
    const int32_t n = grid->offsets[c] - begin;
    const int32_t* v = grid->connectivity.data() + begin;
    const int32_t r = region->values[c];
    if (grid->types[c] == kVtkTetra && n == 4) {
      m.tets.push_back({v[0], v[1], v[2], v[3]});
      m.tet_regions.push_back(r);
    } else if (grid->types[c] == kVtkPyramid && n == 5) {
      m.pyramids.push_back({v[0], v[1], v[2], v[3], v[4]});
      m.pyramid_regions.push_back(r);
    } else if (grid->types[c] == kVtkWedge && n == 6) {
      // The writer's wedge is (p0, p2, p1, p3, p5, p4): undo it.
      m.prisms.push_back({v[0], v[2], v[1], v[3], v[5], v[4]});
      m.prism_regions.push_back(r);
    } else {
      return bad("a volume mesh of tetrahedra, pyramids and wedges was expected");
    }
  }
  out.volume = std::move(m);
  return out;
}

}  // namespace mmt
