// What a picture draws: the faces of a surface or volume mesh with the labels on their sides,
// and the figures of its legend.
#ifndef MMT_CORE_RENDER_RENDER_MESH_H_
#define MMT_CORE_RENDER_RENDER_MESH_H_

#include <cstdint>
#include <optional>
#include <vector>

#include "core/interface_mesh.h"
#include "core/volume_mesh.h"

namespace mmt {

// Per region: its triangles (surface) or elements (volume mesh) and its volume.
struct RegionFigures {
  int32_t label = 0;
  int64_t count = 0;
  double volume_mm3 = 0.0;
};

// The smallest-dihedral-angle element of a volume mesh.
struct WorstElement {
  Vec3 centroid = {0, 0, 0};  // mm
  double min_dihedral_deg = 0.0;
  int32_t region = 0;
};

struct RenderMesh {
  std::vector<Vec3> positions;         // mm
  std::vector<Triangle> triangles;     // the faces drawn (quads split in two)
  std::vector<LabelPair> labels;       // per triangle: its normal points from [0] into [1]
  bool volume = false;                 // figures count elements (else triangles)
  std::vector<RegionFigures> regions;  // sorted by label, every region but kOutsideLabel
  std::optional<WorstElement> worst;   // volume meshes only
};

// The interface mesh: every triangle, regions' triangle counts and enclosed volumes.
RenderMesh RenderMeshOfSurface(const InterfaceMesh& mesh);

// The volume mesh's faces between regions and on its boundary (those it lists, or when it
// lists none, the faces its cells do not share with a cell of the same region), its regions'
// element counts and volumes, and its worst element.
RenderMesh RenderMeshOfVolume(const VolumeMesh& mesh);

}  // namespace mmt

#endif  // MMT_CORE_RENDER_RENDER_MESH_H_
