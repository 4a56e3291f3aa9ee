#include "core/grid/mode_downsample.h"

#include <algorithm>
#include <cstring>

#include "absl/strings/str_format.h"

namespace mmt {

absl::StatusOr<VolumeGeometry> DownsampledGeometry(const VolumeGeometry& g, int factor) {
  if (factor < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("downsample factor %d must be at least 1", factor));
  }
  VolumeGeometry out = g;
  for (int a = 0; a < 3; ++a) {
    out.dims[a] = g.dims[a] / factor;
    out.spacing[a] = g.spacing[a] * factor;
    if (out.dims[a] < 2) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "downsampling %dx%dx%d by %d leaves fewer than 2 voxels along %c", g.dims[0], g.dims[1],
          g.dims[2], factor, "xyz"[a]));
    }
  }
  const double c = 0.5 * (factor - 1);
  out.origin = g.IndexToPhysical(c, c, c);
  return out;
}

ModeDownsampler::ModeDownsampler(const VolumeGeometry& input, LabelType type, int factor)
    : in_dims_(input.dims),
      type_(type),
      factor_(factor),
      out_nx_(input.dims[0] / factor),
      out_ny_(input.dims[1] / factor),
      out_nz_(input.dims[2] / factor) {
  block_.resize(static_cast<size_t>(factor) * input.dims[0] * input.dims[1] * LabelTypeSize(type));
}

template <typename T>
void ModeDownsampler::Reduce(uint8_t* out_bytes) const {
  const int K = factor_;
  const int64_t nx = in_dims_[0], ny = in_dims_[1];
  const T* in = reinterpret_cast<const T*>(block_.data());
  T* out = reinterpret_cast<T*>(out_bytes);
  std::vector<T> v(static_cast<size_t>(K) * K * K);
  for (int64_t oj = 0; oj < out_ny_; ++oj) {
    for (int64_t oi = 0; oi < out_nx_; ++oi) {
      size_t n = 0;
      bool uniform = true;
      const T first = in[(oj * K) * nx + oi * K];
      for (int dz = 0; dz < K; ++dz) {
        for (int dy = 0; dy < K; ++dy) {
          const T* row = in + (dz * ny + oj * K + dy) * nx + oi * K;
          for (int dx = 0; dx < K; ++dx) {
            v[n++] = row[dx];
            uniform &= row[dx] == first;
          }
        }
      }
      if (uniform) {
        out[oj * out_nx_ + oi] = first;
        continue;
      }
      std::sort(v.begin(), v.end());
      T best = v[0];
      size_t best_count = 0;
      for (size_t a = 0; a < n;) {
        size_t b = a;
        while (b < n && v[b] == v[a]) ++b;
        if (b - a > best_count) {  // strict: ties keep the smaller label
          best_count = b - a;
          best = v[a];
        }
        a = b;
      }
      out[oj * out_nx_ + oi] = best;
    }
  }
}

std::shared_ptr<const std::vector<uint8_t>> ModeDownsampler::AddSlice(const uint8_t* slice) {
  const int64_t k = slices_in_++;
  if (k / factor_ >= out_nz_) return nullptr;
  const size_t slice_bytes = static_cast<size_t>(in_dims_[0] * in_dims_[1]) * LabelTypeSize(type_);
  std::memcpy(block_.data() + (k % factor_) * slice_bytes, slice, slice_bytes);
  if (k % factor_ != factor_ - 1) return nullptr;
  auto out = std::make_shared<std::vector<uint8_t>>(
      static_cast<size_t>(out_nx_ * out_ny_) * LabelTypeSize(type_));
  switch (type_) {
    case LabelType::kUint8:
      Reduce<uint8_t>(out->data());
      break;
    case LabelType::kUint16:
      Reduce<uint16_t>(out->data());
      break;
    case LabelType::kInt16:
      Reduce<int16_t>(out->data());
      break;
    case LabelType::kInt32:
      Reduce<int32_t>(out->data());
      break;
  }
  return out;
}

}  // namespace mmt
