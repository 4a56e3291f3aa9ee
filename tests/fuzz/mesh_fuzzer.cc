// libFuzzer: the meshing core on tiny volumes with arbitrary labels and options. Whatever the
// input: no crash, no sanitizer report; a refusal is InvalidArgument; an extracted interface
// mesh has every property the test suite checks (closed regions, no cracks, no duplicates, an
// interface for every adjacent pair), the volume mesh is conforming and agrees with it, two
// threads give the same meshes as one, and smoothing and simplification keep the regions closed.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "core/execution_context.h"
#include "core/grid/label_set.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "tests/fuzz/fuzz_check.h"
#include "tests/piece_support.h"
#include "tests/test_support.h"
#include "tests/volume_support.h"

using mmt::testing::SameBytes;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  mmt::VolumeGeometry g;
  for (int a = 0; a < 3; ++a) {
    g.dims[a] = in.ConsumeIntegralInRange<int64_t>(2, 7);  // LabelVolume needs 2 along each axis
    g.spacing[a] = in.ConsumeFloatingPointInRange<double>(0.05, 4.0);
  }
  const mmt::LabelType type = in.PickValueInArray(
      {mmt::LabelType::kUint8, mmt::LabelType::kUint16, mmt::LabelType::kInt16, mmt::LabelType::kInt32});
  const int32_t palette[] = {0, 1, 2, 3, 7, 255, 1000, -5, 0x7fffffff};
  const int palette_size = in.ConsumeIntegralInRange<int>(1, 9);

  mmt::MeshJobOptions job;
  mmt::MeshOptions& o = job.mesh;
  o.threads = 1;
  o.volume = in.ConsumeBool();
  o.pure_tets = o.volume && in.ConsumeBool();
  if (in.ConsumeBool()) o.exclude = {};
  if (in.ConsumeBool()) o.exclude.push_back(in.ConsumeIntegralInRange<int32_t>(-1, 3));
  o.downsample = in.ConsumeBool() ? in.ConsumeIntegralInRange<int>(1, 3) : 1;
  if (in.ConsumeBool()) {
    mmt::CropBox box;
    for (int a = 0; a < 3; ++a) {
      box.begin[a] = in.ConsumeIntegralInRange<int64_t>(-1, g.dims[a]);
      box.end[a] = in.ConsumeIntegralInRange<int64_t>(-1, g.dims[a] + 1);
    }
    o.crop = box;
  }
  job.smoothing.iterations = in.ConsumeBool() ? in.ConsumeIntegralInRange<int>(0, 3) : 0;
  if (in.ConsumeBool()) job.smoothing.method = mmt::SmoothingMethod::kLaplacian;
  if (in.ConsumeBool()) {
    mmt::SimplifyOptions s;
    s.fractions = {in.ConsumeFloatingPointInRange<double>(0.01, 1.0)};
    job.simplify = s;
  }

  absl::StatusOr<mmt::LabelVolume> volume = mmt::LabelVolume::Create(g, type);
  MMT_FUZZ_CHECK(volume.ok(), volume.status().ToString());
  for (int64_t k = 0; k < g.dims[2]; ++k) {
    for (int64_t j = 0; j < g.dims[1]; ++j) {
      for (int64_t i = 0; i < g.dims[0]; ++i) {
        int32_t label = palette[in.ConsumeIntegralInRange<int>(0, palette_size - 1)];
        if (type == mmt::LabelType::kUint8) label &= 0xff;
        if (type == mmt::LabelType::kUint16) label &= 0xffff;
        if (type == mmt::LabelType::kInt16) label = static_cast<int16_t>(label);
        volume->Set(i, j, k, label);
      }
    }
  }

  const int pieces_asked = in.ConsumeIntegralInRange<int>(1, 4);
  if (!mmt::ValidateMeshJobOptions(job).ok()) return 0;
  mmt::ExecutionContext context;
  absl::StatusOr<mmt::MeshResult> result = mmt::MeshVolume(*volume, o, context);
  if (!result.ok()) {
    MMT_FUZZ_CHECK(result.status().code() == absl::StatusCode::kInvalidArgument,
                   result.status().ToString());
    return 0;
  }
  absl::StatusOr<mmt::LabelVolume> meshed = mmt::PrepareVolume(*volume, o);
  MMT_FUZZ_CHECK(meshed.ok(), meshed.status().ToString());
  MMT_FUZZ_CHECK(mmt::testing::CheckInterfaceMesh(*meshed, result->surface).empty(),
                 mmt::testing::CheckInterfaceMesh(*meshed, result->surface));
  if (o.volume) {
    const mmt::LabelSet excluded(o.exclude);
    const std::string conformity =
        mmt::testing::CheckConformity(result->volume, meshed->geometry(), excluded);
    MMT_FUZZ_CHECK(conformity.empty(), conformity);
    const std::string agrees =
        mmt::testing::CheckAgreesWithSurface(result->volume, result->surface, excluded, 1e-6);
    MMT_FUZZ_CHECK(agrees.empty(), agrees);
  }

  mmt::MeshOptions two = o;
  two.threads = 2;
  absl::StatusOr<mmt::MeshResult> again = mmt::MeshVolume(*volume, two, context);
  MMT_FUZZ_CHECK(again.ok(), again.status().ToString());
  MMT_FUZZ_CHECK(SameBytes(result->surface.positions, again->surface.positions) &&
                     SameBytes(result->surface.triangles, again->surface.triangles) &&
                     SameBytes(result->volume.tets, again->volume.tets),
                 "two threads mesh differently from one");

  // In z-pieces, each by its own pipeline (as a scale-out run meshes them): once stitched, the
  // same meshes.
  mmt::MeshOptions piece_options = o;
  piece_options.crop.reset();
  piece_options.downsample = 1;
  absl::StatusOr<mmt::MeshResult> pieces = mmt::testing::MeshInPieces(*meshed, piece_options, pieces_asked);
  MMT_FUZZ_CHECK(pieces.ok(), pieces.status().ToString());
  const std::string differs = mmt::testing::FirstDifference(*pieces, *result);
  MMT_FUZZ_CHECK(differs.empty(), "stitched pieces: " + differs);

  absl::StatusOr<mmt::RefinedMeshes> refined = mmt::RefineMeshes(job, context, &*result);
  MMT_FUZZ_CHECK(refined.ok(), refined.status().ToString());
  const std::string closed = mmt::testing::CheckRegionsClosed(result->surface);
  MMT_FUZZ_CHECK(closed.empty(), "smoothed: " + closed);
  for (const mmt::SimplifyLevel& level : refined->levels) {
    const std::string level_closed = mmt::testing::CheckRegionsClosed(level.mesh);
    MMT_FUZZ_CHECK(level_closed.empty(), "simplified: " + level_closed);
  }
  return 0;
}
