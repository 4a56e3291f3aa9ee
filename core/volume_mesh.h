// The region-tagged volume mesh: tetrahedra, and in mixed meshes pyramids and prisms.
#ifndef MMT_CORE_VOLUME_MESH_H_
#define MMT_CORE_VOLUME_MESH_H_

#include <array>
#include <cstddef>
#include <cstdint>

#include "core/buffer.h"
#include "core/interface_mesh.h"

namespace mmt {

// Cells are positively oriented in this library's convention (see cube::VolumeCell):
//   tetrahedron (v0..v3): det(v1-v0, v2-v0, v3-v0) > 0;
//   pyramid: base quad v0..v3 cyclic, apex v4, the base's right-hand normal towards the apex;
//   prism: triangles (v0,v1,v2), (v3,v4,v5), edges vi-v(i+3), (v0,v1,v2)'s normal towards v3.
// Writers convert to their format's convention (VTK's wedge is the reverse of this).
using Tetrahedron = std::array<int32_t, 4>;
using Pyramid = std::array<int32_t, 5>;
using Prism = std::array<int32_t, 6>;
using Quad = std::array<int32_t, 4>;

// A tetrahedron's faces, face k opposite corner k, each ordered so that its right-hand normal
// points out of the tetrahedron (positively oriented, as above).
inline std::array<std::array<int32_t, 3>, 4> OutwardFaces(const Tetrahedron& t) {
  return {{{t[1], t[2], t[3]}, {t[0], t[3], t[2]}, {t[0], t[1], t[3]}, {t[0], t[2], t[1]}}};
}

struct VolumeMesh {
  Buffer<GridPoint> grid;       // per vertex (see GridPoint)
  Buffer<Vec3> positions;       // per vertex, mm
  Buffer<Tetrahedron> tets;
  Buffer<int32_t> tet_regions;  // label per tetrahedron
  Buffer<Pyramid> pyramids;
  Buffer<int32_t> pyramid_regions;
  Buffer<Prism> prisms;
  Buffer<int32_t> prism_regions;
  // The faces between regions, and between the meshed part and the rest (the box, excluded
  // regions), in this mesh's numbering, oriented and labelled as the interface mesh's
  // triangles. Quads appear where they are faces of prisms or pyramids (mixed meshes only).
  Buffer<Triangle> face_triangles;
  Buffer<LabelPair> face_triangle_labels;
  Buffer<Quad> face_quads;
  Buffer<LabelPair> face_quad_labels;

  size_t num_vertices() const { return positions.size(); }
  size_t num_cells() const { return tets.size() + pyramids.size() + prisms.size(); }
};

}  // namespace mmt

#endif  // MMT_CORE_VOLUME_MESH_H_
