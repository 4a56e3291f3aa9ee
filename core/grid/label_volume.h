// Label volumes: a regular grid of integer tissue labels with its physical placement.
#ifndef MMT_CORE_GRID_LABEL_VOLUME_H_
#define MMT_CORE_GRID_LABEL_VOLUME_H_

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace mmt {

// Storage type of the labels. Every label is an integer representable as int32.
enum class LabelType : uint8_t { kUint8 = 0, kUint16 = 1, kInt16 = 2, kInt32 = 3 };

size_t LabelTypeSize(LabelType type);
std::string_view LabelTypeName(LabelType type);  // "uint8", "uint16", "int16", "int32"
absl::StatusOr<LabelType> ParseLabelType(std::string_view name);
// Smallest and largest label the type stores.
int64_t LabelTypeMin(LabelType type);
int64_t LabelTypeMax(LabelType type);

// Reserved label of the space outside the volume's box. Input volumes may not use it.
inline constexpr int32_t kOutsideLabel = -1;

// Largest number of voxels along one axis (keeps 12x index coordinates in int32).
inline constexpr int64_t kMaxDim = int64_t{1} << 24;
// Largest number of voxels in all (keeps voxel and node counts in int64 with room to spare).
inline constexpr int64_t kMaxTotalVoxels = int64_t{1} << 48;
// How far the direction matrix may be from orthonormal: |(D^T D - I)_ab| <= this, every a, b.
inline constexpr double kDirectionTolerance = 1e-4;

// Placement of a voxel grid in physical space (millimetres), ITK conventions:
//   physical(i, j, k) = origin + direction * diag(spacing) * (i, j, k)
// where (i, j, k) indexes voxel centres and x (i) varies fastest in memory.
struct VolumeGeometry {
  std::array<int64_t, 3> dims = {0, 0, 0};
  std::array<double, 3> spacing = {1.0, 1.0, 1.0};  // mm, > 0
  std::array<double, 3> origin = {0.0, 0.0, 0.0};   // mm
  // Row-major 3x3 matrix; column a is the unit physical direction of index axis a.
  std::array<double, 9> direction = {1, 0, 0, 0, 1, 0, 0, 0, 1};

  int64_t slice_voxels() const { return dims[0] * dims[1]; }
  int64_t voxel_count() const { return dims[0] * dims[1] * dims[2]; }
  // Physical position of a point given in voxel index units (may be fractional).
  std::array<double, 3> IndexToPhysical(double i, double j, double k) const;
  // Volume of one voxel in mm^3 (spacing product times |det direction|).
  double VoxelVolume() const;
  double DirectionDeterminant() const;

  friend bool operator==(const VolumeGeometry&, const VolumeGeometry&) = default;
};

// OK when the geometry can be meshed: every dim in [2, kMaxDim], at most kMaxTotalVoxels,
// finite positive spacing, finite origin, a finite direction matrix with orthonormal columns
// (within kDirectionTolerance). Otherwise InvalidArgument naming the limit.
absl::Status ValidateGeometry(const VolumeGeometry& geometry);

// A label volume held in memory: geometry plus labels in their storage type, x fastest.
class LabelVolume {
 public:
  LabelVolume() = default;
  // A zero-filled volume. Fails on invalid geometry or when the size overflows.
  static absl::StatusOr<LabelVolume> Create(const VolumeGeometry& geometry, LabelType type);

  const VolumeGeometry& geometry() const { return geometry_; }
  LabelType type() const { return type_; }
  size_t label_size() const { return LabelTypeSize(type_); }
  size_t slice_bytes() const { return static_cast<size_t>(geometry_.slice_voxels()) * label_size(); }

  int32_t Get(int64_t i, int64_t j, int64_t k) const;
  // `label` must fit the storage type (checked by the caller).
  void Set(int64_t i, int64_t j, int64_t k, int32_t label);

  const uint8_t* slice(int64_t k) const { return bytes_.data() + k * slice_bytes(); }
  std::span<const uint8_t> bytes() const { return bytes_; }
  std::span<uint8_t> mutable_bytes() { return bytes_; }

 private:
  int64_t Offset(int64_t i, int64_t j, int64_t k) const {
    return (k * geometry_.dims[1] + j) * geometry_.dims[0] + i;
  }
  VolumeGeometry geometry_;
  LabelType type_ = LabelType::kUint8;
  std::vector<uint8_t> bytes_;
};

// Reads label `index` of a buffer of `type` labels.
int32_t ReadLabel(const uint8_t* data, LabelType type, int64_t index);

// Voxel count of every label present, sorted by label.
using LabelCounts = std::vector<std::pair<int32_t, int64_t>>;
LabelCounts CountLabels(const uint8_t* data, LabelType type, int64_t count);
// Adds counts of `b` into `a` (both sorted by label).
void MergeLabelCounts(const LabelCounts& b, LabelCounts* a);

}  // namespace mmt

#endif  // MMT_CORE_GRID_LABEL_VOLUME_H_
