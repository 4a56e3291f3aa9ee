// From grid points (twelfths of a voxel, index space) to physical positions (mm).
#ifndef MMT_CORE_GRID_GRID_TRANSFORM_H_
#define MMT_CORE_GRID_GRID_TRANSFORM_H_

#include <array>

#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"

namespace mmt {

class GridTransform {
 public:
  explicit GridTransform(const VolumeGeometry& g) : origin_(g.origin), flips_(g.DirectionDeterminant() < 0) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) m_[r * 3 + c] = g.direction[r * 3 + c] * g.spacing[c] / 12.0;
    }
  }

  Vec3 operator()(const GridPoint& p) const {
    return {origin_[0] + m_[0] * p.x + m_[1] * p.y + m_[2] * p.z,
            origin_[1] + m_[3] * p.x + m_[4] * p.y + m_[5] * p.z,
            origin_[2] + m_[6] * p.x + m_[7] * p.y + m_[8] * p.z};
  }

  // True when the direction matrix reverses orientation: index-space counter-clockwise order
  // becomes clockwise in physical space, so triangles and cells must be flipped.
  bool flips() const { return flips_; }

 private:
  std::array<double, 3> origin_;
  std::array<double, 9> m_;  // direction * diag(spacing) / 12, row-major
  bool flips_;
};

}  // namespace mmt

#endif  // MMT_CORE_GRID_GRID_TRANSFORM_H_
