#include "core/render/label_colors.h"

#include <array>
#include <cmath>

namespace mmt {
namespace {

// Distinguishable colours for labels 1..20 (Tableau-20-like, pure red avoided).
constexpr std::array<Rgb, 20> kTable = {
    {{31, 119, 180},  {255, 127, 14},  {44, 160, 44},   {214, 39, 40},   {148, 103, 189},
     {140, 86, 75},   {227, 119, 194}, {188, 189, 34},  {23, 190, 207},  {174, 199, 232},
     {255, 187, 120}, {152, 223, 138}, {255, 152, 150}, {197, 176, 213}, {196, 156, 148},
     {247, 182, 210}, {219, 219, 141}, {158, 218, 229}, {127, 127, 127}, {99, 121, 57}}};

Rgb Hsv(double h, double s, double v) {
  const double c = v * s;
  const double hp = h * 6.0;
  const double x = c * (1.0 - std::fabs(std::fmod(hp, 2.0) - 1.0));
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(hp) % 6) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
      break;
  }
  const double m = v - c;
  auto byte = [&](double t) { return static_cast<uint8_t>(std::lround((t + m) * 255.0)); };
  return {byte(r), byte(g), byte(b)};
}

}  // namespace

Rgb LabelColor(int32_t label) {
  if (label == 0) return {64, 64, 64};
  if (label >= 1 && label <= static_cast<int32_t>(kTable.size())) return kTable[label - 1];
  // Golden-ratio hue walk; saturation and value vary with the label so neighbours differ.
  const uint32_t u = static_cast<uint32_t>(label);
  const double h = std::fmod(u * 0.6180339887498949, 1.0);
  const double s = 0.45 + 0.4 * ((u * 7u) % 5u) / 4.0;
  const double v = 0.6 + 0.3 * ((u * 3u) % 4u) / 3.0;
  return Hsv(h, s, v);
}

}  // namespace mmt
