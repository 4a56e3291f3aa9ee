// Synthetic label volumes: a mouse-trunk-like phantom, nested spheres, i.i.d. random labels.
#ifndef MMT_CORE_GRID_PHANTOM_H_
#define MMT_CORE_GRID_PHANTOM_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"

namespace mmt {

// Labels of the mouse phantom.
enum MouseLabel : int32_t {
  kMouseAir = 0,
  kMouseSkin = 1,
  kMouseSoftTissue = 2,
  kMouseLeftLung = 3,
  kMouseRightLung = 4,
  kMouseHeart = 5,  // touches both lungs
  kMouseLiver = 6,
  kMouseBone = 7,  // spine (vertebrae) and ribs
  kMouseKidney = 8,
};
// Name of a mouse phantom label ("air", "skin", ...).
std::string MouseLabelName(int32_t label);

// A mouse trunk along z: size x (3/4 size) x size voxels, spacing 32/size mm in x and y and
// 48/size mm in z (a 32 x 24 x 48 mm box centred on the origin); skin, soft tissue, two lungs, a
// heart touching both, liver, spine with vertebrae, thin ribs, two kidneys. uint8. size >= 16.
absl::StatusOr<LabelVolume> MousePhantom(int64_t size);

// `labels` - 1 concentric spheres (labels 1 ... labels-1 from the outside in) in a size^3 box of
// background 0, 1 mm voxels. uint8 (uint16 above 256 labels).
absl::StatusOr<LabelVolume> SpheresPhantom(int64_t size, int labels);

// i.i.d. labels uniform over 0 ... labels-1 in a size^3 box, 1 mm voxels, deterministic for a
// seed. uint8 up to 256 labels, uint16 up to 65536; more is an error.
absl::StatusOr<LabelVolume> RandomPhantom(int64_t size, int labels, uint64_t seed);

}  // namespace mmt

#endif  // MMT_CORE_GRID_PHANTOM_H_
