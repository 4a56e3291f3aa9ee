#include "core/grid/label_volume.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace mmt {

size_t LabelTypeSize(LabelType type) {
  switch (type) {
    case LabelType::kUint8:
      return 1;
    case LabelType::kUint16:
    case LabelType::kInt16:
      return 2;
    case LabelType::kInt32:
      return 4;
  }
  return 1;
}

std::string_view LabelTypeName(LabelType type) {
  switch (type) {
    case LabelType::kUint8:
      return "uint8";
    case LabelType::kUint16:
      return "uint16";
    case LabelType::kInt16:
      return "int16";
    case LabelType::kInt32:
      return "int32";
  }
  return "unknown";
}

absl::StatusOr<LabelType> ParseLabelType(std::string_view name) {
  for (LabelType t :
       {LabelType::kUint8, LabelType::kUint16, LabelType::kInt16, LabelType::kInt32}) {
    if (name == LabelTypeName(t)) return t;
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown label type '", std::string(name),
                                                 "' (expected uint8, uint16, int16 or int32)"));
}

int64_t LabelTypeMin(LabelType type) {
  switch (type) {
    case LabelType::kUint8:
    case LabelType::kUint16:
      return 0;
    case LabelType::kInt16:
      return std::numeric_limits<int16_t>::min();
    case LabelType::kInt32:
      return std::numeric_limits<int32_t>::min();
  }
  return 0;
}

int64_t LabelTypeMax(LabelType type) {
  switch (type) {
    case LabelType::kUint8:
      return 255;
    case LabelType::kUint16:
      return 65535;
    case LabelType::kInt16:
      return std::numeric_limits<int16_t>::max();
    case LabelType::kInt32:
      return std::numeric_limits<int32_t>::max();
  }
  return 0;
}

std::array<double, 3> VolumeGeometry::IndexToPhysical(double i, double j, double k) const {
  const double s[3] = {i * spacing[0], j * spacing[1], k * spacing[2]};
  std::array<double, 3> p;
  for (int r = 0; r < 3; ++r) {
    p[r] = origin[r] + direction[r * 3 + 0] * s[0] + direction[r * 3 + 1] * s[1] +
           direction[r * 3 + 2] * s[2];
  }
  return p;
}

double VolumeGeometry::DirectionDeterminant() const {
  const auto& d = direction;
  return d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6]) +
         d[2] * (d[3] * d[7] - d[4] * d[6]);
}

double VolumeGeometry::VoxelVolume() const {
  return spacing[0] * spacing[1] * spacing[2] * std::abs(DirectionDeterminant());
}

absl::Status ValidateGeometry(const VolumeGeometry& g) {
  static constexpr char kAxis[] = "xyz";
  for (int a = 0; a < 3; ++a) {
    if (g.dims[a] < 2) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "volume is %d voxel%s thick along %c (dims %dx%dx%d): meshing needs at least 2 voxels "
          "along every axis",
          g.dims[a], g.dims[a] == 1 ? "" : "s", kAxis[a], g.dims[0], g.dims[1], g.dims[2]));
    }
    if (g.dims[a] > kMaxDim) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "volume has %d voxels along %c, more than mmt's fixed limit of %d (2^24) per axis",
          g.dims[a], kAxis[a], kMaxDim));
    }
    if (!std::isfinite(g.spacing[a]) || !(g.spacing[a] > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("voxel spacing along %c is %g: it must be a finite positive number of mm",
                          kAxis[a], g.spacing[a]));
    }
    if (!std::isfinite(g.origin[a])) {
      return absl::InvalidArgumentError(
          absl::StrFormat("origin along %c is %g: it must be finite", kAxis[a], g.origin[a]));
    }
  }
  // dims <= 2^24 each: the product of two fits in int64; bound the third against it.
  if (g.dims[0] * g.dims[1] > kMaxTotalVoxels / g.dims[2]) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "volume of %dx%dx%d voxels is too large: mmt's fixed limit is 2^48 voxels in all (a "
        "server's --max-voxels is lower)",
        g.dims[0], g.dims[1], g.dims[2]));
  }
  for (double d : g.direction) {
    if (!std::isfinite(d)) {
      return absl::InvalidArgumentError("direction matrix holds a non-finite entry");
    }
  }
  if (std::abs(g.DirectionDeterminant()) < 1e-6) {
    return absl::InvalidArgumentError("direction matrix is singular");
  }
  // Orthonormal columns: D^T D = I within kDirectionTolerance in every entry. A sheared or
  // scaled matrix would place the mesh at positions no voxel grid has (scale goes in spacing).
  for (int a = 0; a < 3; ++a) {
    for (int b = a; b < 3; ++b) {
      double dot = 0;
      for (int r = 0; r < 3; ++r) dot += g.direction[r * 3 + a] * g.direction[r * 3 + b];
      const double want = a == b ? 1.0 : 0.0;
      if (std::abs(dot - want) > kDirectionTolerance) {
        return absl::InvalidArgumentError(
            a == b ? absl::StrFormat("direction matrix is not orthonormal: its %c column has "
                                     "length %g, not 1 (tolerance %g on D^T D = I; scale belongs "
                                     "in the spacing)",
                                     kAxis[a], std::sqrt(dot), kDirectionTolerance)
                   : absl::StrFormat("direction matrix is not orthonormal: its %c and %c columns "
                                     "have dot product %g, not 0 (tolerance %g on D^T D = I)",
                                     kAxis[a], kAxis[b], dot, kDirectionTolerance));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<LabelVolume> LabelVolume::Create(const VolumeGeometry& geometry, LabelType type) {
  absl::Status status = ValidateGeometry(geometry);
  if (!status.ok()) return status;
  const int64_t count = geometry.voxel_count();
  const uint64_t bytes = static_cast<uint64_t>(count) * LabelTypeSize(type);
  if (bytes > (uint64_t{1} << 40)) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("volume of %d voxels is too large to hold in memory", count));
  }
  LabelVolume v;
  v.geometry_ = geometry;
  v.type_ = type;
  v.bytes_.assign(static_cast<size_t>(bytes), 0);
  return v;
}

int32_t ReadLabel(const uint8_t* data, LabelType type, int64_t index) {
  switch (type) {
    case LabelType::kUint8:
      return data[index];
    case LabelType::kUint16: {
      uint16_t v;
      std::memcpy(&v, data + 2 * index, 2);
      return v;
    }
    case LabelType::kInt16: {
      int16_t v;
      std::memcpy(&v, data + 2 * index, 2);
      return v;
    }
    case LabelType::kInt32: {
      int32_t v;
      std::memcpy(&v, data + 4 * index, 4);
      return v;
    }
  }
  return 0;
}

int32_t LabelVolume::Get(int64_t i, int64_t j, int64_t k) const {
  return ReadLabel(bytes_.data(), type_, Offset(i, j, k));
}

void LabelVolume::Set(int64_t i, int64_t j, int64_t k, int32_t label) {
  const int64_t o = Offset(i, j, k);
  switch (type_) {
    case LabelType::kUint8:
      bytes_[o] = static_cast<uint8_t>(label);
      break;
    case LabelType::kUint16: {
      const uint16_t v = static_cast<uint16_t>(label);
      std::memcpy(bytes_.data() + 2 * o, &v, 2);
      break;
    }
    case LabelType::kInt16: {
      const int16_t v = static_cast<int16_t>(label);
      std::memcpy(bytes_.data() + 2 * o, &v, 2);
      break;
    }
    case LabelType::kInt32:
      std::memcpy(bytes_.data() + 4 * o, &label, 4);
      break;
  }
}

namespace {

template <typename T>
LabelCounts CountDense(const uint8_t* data, int64_t count, int32_t offset, size_t range) {
  std::vector<int64_t> hist(range, 0);
  const T* labels = reinterpret_cast<const T*>(data);
  for (int64_t n = 0; n < count; ++n) ++hist[static_cast<int32_t>(labels[n]) - offset];
  LabelCounts out;
  for (size_t v = 0; v < range; ++v) {
    if (hist[v] > 0) out.emplace_back(static_cast<int32_t>(v) + offset, hist[v]);
  }
  return out;
}

}  // namespace

LabelCounts CountLabels(const uint8_t* data, LabelType type, int64_t count) {
  switch (type) {
    case LabelType::kUint8:
      return CountDense<uint8_t>(data, count, 0, 256);
    case LabelType::kUint16:
      return CountDense<uint16_t>(data, count, 0, 65536);
    case LabelType::kInt16:
      return CountDense<int16_t>(data, count, -32768, 65536);
    case LabelType::kInt32: {
      std::map<int32_t, int64_t> m;
      int32_t run_label = 0;
      int64_t run = 0;
      for (int64_t n = 0; n < count; ++n) {
        int32_t v;
        std::memcpy(&v, data + 4 * n, 4);
        if (run > 0 && v == run_label) {
          ++run;
          continue;
        }
        if (run > 0) m[run_label] += run;
        run_label = v;
        run = 1;
      }
      if (run > 0) m[run_label] += run;
      return LabelCounts(m.begin(), m.end());
    }
  }
  return {};
}

void MergeLabelCounts(const LabelCounts& b, LabelCounts* a) {
  LabelCounts out;
  out.reserve(a->size() + b.size());
  size_t i = 0, j = 0;
  while (i < a->size() || j < b.size()) {
    if (j == b.size() || (i < a->size() && (*a)[i].first < b[j].first)) {
      out.push_back((*a)[i++]);
    } else if (i == a->size() || b[j].first < (*a)[i].first) {
      out.push_back(b[j++]);
    } else {
      out.emplace_back((*a)[i].first, (*a)[i].second + b[j].second);
      ++i;
      ++j;
    }
  }
  *a = std::move(out);
}

}  // namespace mmt
