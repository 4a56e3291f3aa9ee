#include "core/io/vtk_writer.h"

#include "absl/strings/str_format.h"
#include "core/io/atomic_file.h"
#include "core/io/output_file.h"

namespace mmt {
namespace {

// One appended block: UInt64 byte count, then the bytes.
struct Block {
  const void* data;
  uint64_t bytes;
};

}  // namespace

absl::Status WriteVtu(const std::string& path, const VtkGrid& grid) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    std::vector<Block> blocks;
    uint64_t offset = 0;
    auto array = [&](const char* type, const std::string& name, int components, const void* data,
                     uint64_t bytes) {
      out.Text(absl::StrFormat(
          "        <DataArray type=\"%s\" Name=\"%s\" NumberOfComponents=\"%d\" format=\"appended\" "
          "offset=\"%d\"/>\n",
          type, name, components, offset));
      blocks.push_back({data, bytes});
      offset += sizeof(uint64_t) + bytes;
    };
    out.Text(
        "<?xml version=\"1.0\"?>\n"
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
        "header_type=\"UInt64\">\n"
        "  <UnstructuredGrid>\n");
    out.Text(absl::StrFormat("    <Piece NumberOfPoints=\"%d\" NumberOfCells=\"%d\">\n",
                             grid.points.size(), grid.types.size()));
    out.Text("      <Points>\n");
    array("Float64", "Points", 3, grid.points.data(), grid.points.size_bytes());
    out.Text("      </Points>\n      <Cells>\n");
    array("Int32", "connectivity", 1, grid.connectivity.data(), grid.connectivity.size_bytes());
    array("Int32", "offsets", 1, grid.offsets.data(), grid.offsets.size_bytes());
    array("UInt8", "types", 1, grid.types.data(), grid.types.size_bytes());
    out.Text("      </Cells>\n      <CellData>\n");
    for (const VtkCellArray& a : grid.cell_data) {
      array("Int32", a.name, a.components, a.values.data(), a.values.size_bytes());
    }
    out.Text("      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n");
    out.Text("  <AppendedData encoding=\"raw\">\n   _");
    for (const Block& b : blocks) {
      out.Little<uint64_t>(b.bytes);
      out.Write(b.data, b.bytes);
    }
    out.Text("\n  </AppendedData>\n</VTKFile>\n");
    return out.Close();
  });
}

absl::Status WriteLegacyVtk(const std::string& path, const VtkGrid& grid, const std::string& title) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    const size_t cells = grid.types.size();
    out.Text("# vtk DataFile Version 4.2\n" + title + "\nBINARY\nDATASET UNSTRUCTURED_GRID\n");
    out.Text(absl::StrFormat("POINTS %d double\n", grid.points.size()));
    for (const Vec3& p : grid.points) {
      for (double c : p) out.Big(c);
    }
    out.Text(absl::StrFormat("\nCELLS %d %d\n", cells, cells + grid.connectivity.size()));
    int32_t begin = 0;
    for (size_t c = 0; c < cells; ++c) {
      const int32_t end = grid.offsets[c];
      out.Big<int32_t>(end - begin);
      for (int32_t i = begin; i < end; ++i) out.Big<int32_t>(grid.connectivity[i]);
      begin = end;
    }
    out.Text(absl::StrFormat("\nCELL_TYPES %d\n", cells));
    for (uint8_t t : grid.types) out.Big<int32_t>(t);
    out.Text(absl::StrFormat("\nCELL_DATA %d\nFIELD FieldData %d\n", cells, grid.cell_data.size()));
    for (const VtkCellArray& a : grid.cell_data) {
      out.Text(absl::StrFormat("%s %d %d int\n", a.name, a.components, cells));
      for (int32_t v : a.values) out.Big(v);
      out.Text("\n");
    }
    return out.Close();
  });
}

}  // namespace mmt
