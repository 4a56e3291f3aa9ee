// A guard against image readers that mesh a damaged file as if it were whole.
//
// niftilib reads a truncated .nii or .nii.gz without a word (the missing voxels stay zero) and
// never reads gzip's trailer, so a flipped byte (a CRC-32 failure) goes unseen too; MetaIO and
// teem check less than they could. This parses the headers of NIfTI-1/2 (.nii, .nii.gz), NRRD
// (.nrrd, .nhdr + data file) and MetaImage (.mha, .mhd + data file) itself, works out the voxel
// data each promises, and reads that data through: raw data must be all there; compressed data
// (gzip, zlib, bzip2) must decompress to at least the promised bytes, end where its stream
// ends, and pass its own checks (gzip CRC-32 and ISIZE, zlib Adler-32, bzip2 block and stream
// CRCs). The image itself is still read by ITK afterwards.
#ifndef MMT_CORE_IO_DATA_COMPLETENESS_H_
#define MMT_CORE_IO_DATA_COMPLETENESS_H_

#include <string>

#include "absl/status/status.h"

namespace mmt {

// OK when the file's voxel data is complete and intact, or when its header is one this check
// cannot interpret (the reader then reports it). Otherwise InvalidArgument naming the file
// (the data file, for a detached header), the bytes expected and the bytes found, e.g.
// "'a.nii.gz' is damaged: its gzip stream ends after 20000 of 60248 compressed bytes (cut
// short): 151234 of 262496 bytes decompressed".
absl::Status CheckImageDataComplete(const std::string& path);

}  // namespace mmt

#endif  // MMT_CORE_IO_DATA_COMPLETENESS_H_
