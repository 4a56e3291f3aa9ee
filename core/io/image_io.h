// Label volumes from and to image files (NIfTI, NRRD, MetaImage) through ITK.
#ifndef MMT_CORE_IO_IMAGE_IO_H_
#define MMT_CORE_IO_IMAGE_IO_H_

#include <string>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"

namespace mmt {

// Reads a 3-D single-component label image: .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd. Geometry
// in ITK's physical space (LPS, mm). Integer images keep their type (int8 widens to int16;
// unsigned 32/64-bit and 64-bit labels must fit int32). Floating-point images are accepted only
// when every voxel holds a whole number, stored in the smallest type that holds them all.
absl::StatusOr<LabelVolume> ReadLabelVolume(const std::string& path);

// Writes a label image in the format of the path's extension (.nii.gz compressed). The file
// appears complete or not at all.
absl::Status WriteLabelVolume(const std::string& path, const LabelVolume& volume);

}  // namespace mmt

#endif  // MMT_CORE_IO_IMAGE_IO_H_
