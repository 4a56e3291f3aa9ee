#include "core/grid/phantom.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "absl/strings/str_format.h"

namespace mmt {
namespace {

absl::Status CheckSize(int64_t size, int64_t min) {
  if (size < min || size > 4096) {
    return absl::InvalidArgumentError(
        absl::StrFormat("phantom size %d must be between %d and 4096 voxels", size, min));
  }
  return absl::OkStatus();
}

absl::StatusOr<LabelType> TypeForLabels(int labels) {
  if (labels < 2) {
    return absl::InvalidArgumentError(
        absl::StrFormat("a phantom needs at least 2 labels (got %d)", labels));
  }
  if (labels <= 256) return LabelType::kUint8;
  if (labels <= 65536) return LabelType::kUint16;
  return absl::InvalidArgumentError(absl::StrFormat(
      "%d labels do not fit the phantom's uint16 output type (at most 65536)", labels));
}

// (x/a)^2 + (y/b)^2 + (z/c)^2 about a centre: < 1 inside the ellipsoid.
double Ellipsoid(double x, double y, double z, double cx, double cy, double cz, double a, double b,
                 double c) {
  const double u = (x - cx) / a, v = (y - cy) / b, w = (z - cz) / c;
  return u * u + v * v + w * w;
}

}  // namespace

std::string MouseLabelName(int32_t label) {
  static const char* const kNames[] = {"air",   "skin",  "soft_tissue", "left_lung", "right_lung",
                                       "heart", "liver", "bone",        "kidney"};
  if (label >= 0 && label < 9) return kNames[label];
  return absl::StrFormat("label_%d", label);
}

absl::StatusOr<LabelVolume> MousePhantom(int64_t size) {
  if (absl::Status s = CheckSize(size, 16); !s.ok()) return s;
  VolumeGeometry g;
  g.dims = {size, size * 3 / 4, size};
  g.spacing = {32.0 / size, 32.0 / size, 48.0 / size};
  // Centre the box on the physical origin.
  for (int a = 0; a < 3; ++a) g.origin[a] = -0.5 * (g.dims[a] - 1) * g.spacing[a];
  absl::StatusOr<LabelVolume> volume = LabelVolume::Create(g, LabelType::kUint8);
  if (!volume.ok()) return volume.status();
  uint8_t* out = volume->mutable_bytes().data();

  // Skin: 0.45 mm, but at least two voxels so that no tetrahedron edge jumps across it.
  const double skin = std::max(0.45, 2.01 * std::max(g.spacing[0], g.spacing[2]));
  // Trunk: an elliptic cross-section (13 x 10 mm) that narrows towards both ends (|z| < 22).
  auto trunk = [](double x, double y, double z) {
    const double zn = z / 22.0;
    const double taper = 1.0 - zn * zn * zn * zn;
    if (taper <= 0.0) return 2.0;
    const double s = std::sqrt(taper);
    return std::sqrt((x / (13.0 * s)) * (x / (13.0 * s)) + (y / (10.0 * s)) * (y / (10.0 * s)));
  };
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    const double z = g.origin[2] + k * g.spacing[2];
    for (int64_t j = 0; j < g.dims[1]; ++j) {
      const double y = g.origin[1] + j * g.spacing[1];
      for (int64_t i = 0; i < g.dims[0]; ++i) {
        const double x = g.origin[0] + i * g.spacing[0];
        int32_t label = kMouseAir;
        const double body = trunk(x, y, z);
        if (body < 1.0) {
          // Skin: points within `skin` of the outside along any axis, so it wraps the ends too.
          const bool deep = trunk(x + skin, y, z) < 1.0 && trunk(x - skin, y, z) < 1.0 &&
                            trunk(x, y + skin, z) < 1.0 && trunk(x, y - skin, z) < 1.0 &&
                            trunk(x, y, z + skin) < 1.0 && trunk(x, y, z - skin) < 1.0;
          label = deep ? kMouseSoftTissue : kMouseSkin;
          if (deep) {
            if (Ellipsoid(x, y, z, -1.0, 1.5, -2.0, 9.0, 6.0, 5.5) < 1.0) label = kMouseLiver;
            for (double side : {-1.0, 1.0}) {
              if (Ellipsoid(x, y, z, 5.0 * side, -4.5, -10.0, 2.2, 2.6, 3.6) < 1.0) {
                label = kMouseKidney;
              }
              if (Ellipsoid(x, y, z, 5.2 * side, -0.5, 10.0, 4.2, 5.0, 7.0) < 1.0) {
                label = side < 0 ? kMouseLeftLung : kMouseRightLung;
              }
            }
            if (Ellipsoid(x, y, z, 0.3, 1.8, 8.5, 3.6, 3.4, 4.6) < 1.0) label = kMouseHeart;
            // Ribs: thin hoops under the skin around the thorax, open at the belly (y > 4).
            if (z > 1.0 && z < 19.0 && y < 4.0) {
              const double phase = std::fmod(z - 1.0, 2.4);
              if (phase < 0.45 && body > 0.80 && body < 0.86) label = kMouseBone;
            }
            // Spine: vertebrae along z under the back, inside the soft tissue.
            const double zn = z / 22.0;
            const double b = 10.0 * std::sqrt(std::max(0.0, 1.0 - zn * zn * zn * zn));
            const double sy = -0.72 * b;
            const double vr = 1.4 + 0.35 * std::cos(2.0 * std::numbers::pi * z / 2.6);
            if (std::abs(z) < 18.0 && (x * x + (y - sy) * (y - sy)) < vr * vr) label = kMouseBone;
          }
        }
        out[(k * g.dims[1] + j) * g.dims[0] + i] = static_cast<uint8_t>(label);
      }
    }
  }
  return volume;
}

absl::StatusOr<LabelVolume> SpheresPhantom(int64_t size, int labels) {
  if (absl::Status s = CheckSize(size, 4); !s.ok()) return s;
  absl::StatusOr<LabelType> type = TypeForLabels(labels);
  if (!type.ok()) return type.status();
  VolumeGeometry g;
  g.dims = {size, size, size};
  absl::StatusOr<LabelVolume> volume = LabelVolume::Create(g, *type);
  if (!volume.ok()) return volume.status();
  const double c = 0.5 * (size - 1), outer = 0.45 * size;
  for (int64_t k = 0; k < size; ++k) {
    for (int64_t j = 0; j < size; ++j) {
      for (int64_t i = 0; i < size; ++i) {
        const double r = std::sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c));
        // Shell l (1-based) spans radii (outer * (l - 1) / n, outer * l / n] from the inside.
        const int n = labels - 1;
        int32_t label = 0;
        if (r < outer) label = n - static_cast<int>(r / outer * n);
        volume->Set(i, j, k, label);
      }
    }
  }
  return volume;
}

absl::StatusOr<LabelVolume> RandomPhantom(int64_t size, int labels, uint64_t seed) {
  if (absl::Status s = CheckSize(size, 2); !s.ok()) return s;
  absl::StatusOr<LabelType> type = TypeForLabels(labels);
  if (!type.ok()) return type.status();
  VolumeGeometry g;
  g.dims = {size, size, size};
  absl::StatusOr<LabelVolume> volume = LabelVolume::Create(g, *type);
  if (!volume.ok()) return volume.status();
  std::mt19937_64 rng(seed);
  for (int64_t k = 0; k < size; ++k) {
    for (int64_t j = 0; j < size; ++j) {
      for (int64_t i = 0; i < size; ++i) {
        volume->Set(i, j, k, static_cast<int32_t>(rng() % static_cast<uint64_t>(labels)));
      }
    }
  }
  return volume;
}

}  // namespace mmt
