// Gmsh MSH 4.1 files, ASCII or binary.
#ifndef MMT_CORE_IO_GMSH_WRITER_H_
#define MMT_CORE_IO_GMSH_WRITER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/interface_mesh.h"

namespace mmt {

// Gmsh element type codes.
inline constexpr int kGmshTriangle = 2;
inline constexpr int kGmshQuad = 3;
inline constexpr int kGmshTetra = 4;
inline constexpr int kGmshPrism = 6;
inline constexpr int kGmshPyramid = 7;

// A model entity (surface dim 2, volume dim 3) with one physical group.
struct GmshEntity {
  int dim = 2;
  int tag = 1;
  int physical_tag = 1;
  std::string physical_name;
};

// Elements of one type on one entity; `nodes` holds 0-based node indices, nodes_per_element
// per element.
struct GmshElementBlock {
  int entity_dim = 2;
  int entity_tag = 1;
  int element_type = kGmshTriangle;
  int nodes_per_element = 3;
  std::vector<int32_t> nodes;
};

struct GmshMesh {
  std::span<const Vec3> nodes;
  std::vector<GmshEntity> entities;
  std::vector<GmshElementBlock> blocks;
};

// Node and element tags are 1-based, in the order given. All nodes are listed in one block on the
// first entity of the highest dimension.
absl::Status WriteGmsh(const std::string& path, const GmshMesh& mesh, bool binary);

}  // namespace mmt

#endif  // MMT_CORE_IO_GMSH_WRITER_H_
