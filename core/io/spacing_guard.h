// A guard against image readers that repair bad voxel spacing silently.
//
// niftilib replaces zero and NaN pixdim with 1 before ITK sees them, and teem reads a NaN NRRD
// spacing as "unknown", which ITK turns into 1: either way a volume would be meshed at a wrong
// scale without a word. This checks the raw spacing fields of NIfTI-1/2 and NRRD headers (the
// image itself is still read by ITK).
#ifndef MMT_CORE_IO_SPACING_GUARD_H_
#define MMT_CORE_IO_SPACING_GUARD_H_

#include <string>

#include "absl/status/status.h"

namespace mmt {

// InvalidArgument naming the axis when a NIfTI (.nii, .nii.gz), NRRD (.nrrd, .nhdr) or
// MetaImage (.mha, .mhd) header holds a zero, negative or non-finite spacing for one of the first three axes; OK for other
// formats and for headers it cannot interpret (the reader then reports those).
absl::Status CheckRawSpacing(const std::string& path);

}  // namespace mmt

#endif  // MMT_CORE_IO_SPACING_GUARD_H_
