// One fixed colour per label, the same in every picture mmt draws.
#ifndef MMT_CORE_RENDER_LABEL_COLORS_H_
#define MMT_CORE_RENDER_LABEL_COLORS_H_

#include <cstdint>

namespace mmt {

// 8-bit sRGB.
struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// Label 0 (background) is dark grey, labels 1..20 come from a fixed table of distinguishable
// colours, larger (and negative) labels from a golden-ratio walk around the hue circle. A pure
// function of the label: never white (the picture's background) nor pure black or red (lines
// and the worst-element mark).
Rgb LabelColor(int32_t label);

// The picture's background, the slices' line colour and the worst-element mark.
inline constexpr Rgb kBackground = {255, 255, 255};
inline constexpr Rgb kLineColor = {0, 0, 0};
inline constexpr Rgb kMarkColor = {255, 0, 0};

}  // namespace mmt

#endif  // MMT_CORE_RENDER_LABEL_COLORS_H_
