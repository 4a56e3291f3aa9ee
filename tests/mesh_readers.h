// Readers for the files mmt writes, for round-trip tests (independent of the writers' code).
#ifndef MMT_TESTS_MESH_READERS_H_
#define MMT_TESTS_MESH_READERS_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/interface_mesh.h"

namespace mmt::testing {

// Cells of one kind with their int32 cell arrays, as read from a file.
struct ReadMesh {
  std::vector<Vec3> points;
  std::vector<std::vector<int32_t>> cells;  // vertex ids per cell
  std::vector<int> cell_types;              // the file's type code per cell
  std::map<std::string, std::vector<int32_t>> cell_data;  // flattened, per cell components
  // Gmsh: physical tag per element and the names of physical groups by (dim, tag).
  std::vector<int> physical;
  std::map<std::pair<int, int>, std::string> physical_names;
};

absl::StatusOr<ReadMesh> ReadVtuFile(const std::string& path);
absl::StatusOr<ReadMesh> ReadLegacyVtkFile(const std::string& path);
absl::StatusOr<ReadMesh> ReadPlyFile(const std::string& path);  // binary little-endian
absl::StatusOr<ReadMesh> ReadMshFile(const std::string& path);  // 4.1, ASCII or binary
absl::StatusOr<ReadMesh> ReadStlFile(const std::string& path);  // binary; vertices merged
absl::StatusOr<ReadMesh> ReadObjFile(const std::string& path);
absl::StatusOr<ReadMesh> ReadOffFile(const std::string& path);
// Volume formats: cell_data "ref" holds the Medit reference / TetGen attribute / MMC label;
// cell_types the number of vertices (Medit, TetGen .ele: 4; faces in .face: 3).
absl::StatusOr<ReadMesh> ReadMeditFile(const std::string& path);
absl::StatusOr<ReadMesh> ReadTetGenFiles(const std::string& node_path, const std::string& ele_path);
absl::StatusOr<ReadMesh> ReadTetGenFaces(const std::string& face_path);
absl::StatusOr<ReadMesh> ReadMmcFiles(const std::string& node_path, const std::string& elem_path);

}  // namespace mmt::testing

#endif  // MMT_TESTS_MESH_READERS_H_
