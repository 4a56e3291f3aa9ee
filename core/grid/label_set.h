// A set of labels with constant-time membership for the label types' usual ranges.
#ifndef MMT_CORE_GRID_LABEL_SET_H_
#define MMT_CORE_GRID_LABEL_SET_H_

#include <algorithm>
#include <cstdint>
#include <vector>

namespace mmt {

class LabelSet {
 public:
  LabelSet() = default;
  explicit LabelSet(std::vector<int32_t> labels) : labels_(std::move(labels)) {
    std::sort(labels_.begin(), labels_.end());
    labels_.erase(std::unique(labels_.begin(), labels_.end()), labels_.end());
    bits_.assign(kDenseRange / 64, 0);
    for (int32_t l : labels_) {
      if (l >= kDenseMin && l < kDenseMin + kDenseRange) {
        const int64_t b = int64_t{l} - kDenseMin;
        bits_[b >> 6] |= uint64_t{1} << (b & 63);
      }
    }
  }

  bool Contains(int32_t label) const {
    if (labels_.empty()) return false;
    if (label >= kDenseMin && label < kDenseMin + kDenseRange) {
      const int64_t b = int64_t{label} - kDenseMin;
      return (bits_[b >> 6] >> (b & 63)) & 1;
    }
    return std::binary_search(labels_.begin(), labels_.end(), label);
  }
  bool empty() const { return labels_.empty(); }
  const std::vector<int32_t>& labels() const { return labels_; }  // sorted, distinct

 private:
  // Dense over [-32768, 65536): every int16 and uint16 label.
  static constexpr int32_t kDenseMin = -32768;
  static constexpr int64_t kDenseRange = 98304;
  std::vector<int32_t> labels_;
  std::vector<uint64_t> bits_;
};

}  // namespace mmt

#endif  // MMT_CORE_GRID_LABEL_SET_H_
