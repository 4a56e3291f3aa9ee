// libFuzzer: the server's request-stream parser on arbitrary bytes. An input is a sequence of
// records, each a 2-byte little-endian length and that many bytes of a serialized MeshRequest:
// the first is parsed as the volume header, the rest as its slabs. Nothing may crash or leak;
// every refusal is InvalidArgument; an accepted slab decompresses to exactly its slices; a
// complete upload of a tiny volume (or piece) meshes with the header's options as the server
// meshes it.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "core/execution_context.h"
#include "core/mesh_job.h"
#include "core/mesh_pipeline.h"
#include "core/sweep/mesh_sink.h"
#include "mmt/v1/mesh_service.pb.h"
#include "proto/request_messages.h"
#include "proto/slab_stream.h"
#include "tests/fuzz/fuzz_check.h"

namespace {

std::vector<std::string_view> Records(const uint8_t* data, size_t size) {
  std::vector<std::string_view> records;
  size_t at = 0;
  while (at + 2 <= size) {
    const size_t n = data[at] | (size_t{data[at + 1]} << 8);
    at += 2;
    if (n > size - at) break;
    records.emplace_back(reinterpret_cast<const char*>(data) + at, n);
    at += n;
  }
  return records;
}

constexpr int64_t kMaxVoxels = 1 << 12;     // the fuzzer's --max-voxels
constexpr int64_t kMaxMeshedVoxels = 400;   // uploads small enough to mesh on every input

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using mmt::v1::MeshRequest;
  const std::vector<std::string_view> records = Records(data, size);
  if (records.empty()) return 0;
  MeshRequest first;
  if (!first.ParseFromArray(records[0].data(), static_cast<int>(records[0].size())) ||
      !first.has_header()) {
    return 0;
  }
  absl::StatusOr<mmt::VolumeRequest> request = mmt::ParseVolumeHeader(first.header());
  if (!request.ok()) {
    MMT_FUZZ_CHECK(request.status().code() == absl::StatusCode::kInvalidArgument,
                   request.status().ToString());
    return 0;
  }
  MMT_FUZZ_CHECK(mmt::ValidateMeshJobOptions(request->job).ok(), "a parsed header has bad options");
  if (request->geometry.voxel_count() > kMaxVoxels) return 0;

  mmt::SlabStream upload(*request, 64);
  std::string volume_bytes;
  for (size_t i = 1; i < records.size(); ++i) {
    MeshRequest m;
    if (!m.ParseFromArray(records[i].data(), static_cast<int>(records[i].size())) || !m.has_slab()) {
      break;
    }
    absl::StatusOr<std::shared_ptr<const std::string>> slices = upload.Accept(m.slab());
    if (!slices.ok()) {
      MMT_FUZZ_CHECK(slices.status().code() == absl::StatusCode::kInvalidArgument,
                     slices.status().ToString());
      break;
    }
    MMT_FUZZ_CHECK((*slices)->size() == m.slab().slice_count() * upload.slice_bytes(),
                   "a slab decompressed to the wrong size");
    volume_bytes += **slices;
  }
  const mmt::VolumeGeometry& g = request->geometry;
  const int64_t uploaded = static_cast<int64_t>(volume_bytes.size() / mmt::LabelTypeSize(request->type));
  if (!upload.complete() || uploaded > kMaxMeshedVoxels) return 0;

  // As the server meshes it: the uploaded slices (the piece's, for a piece) through a pipeline.
  mmt::MeshJobOptions job = request->job;
  job.mesh.threads = 1;
  mmt::ExecutionContext context;
  mmt::MeshBuilder sink{mmt::GridTransform(g)};
  absl::StatusOr<std::unique_ptr<mmt::MeshPipeline>> pipeline =
      mmt::MeshPipeline::Create(g, request->type, job.mesh, &sink, &context);
  if (!pipeline.ok()) {
    MMT_FUZZ_CHECK(pipeline.status().code() == absl::StatusCode::kInvalidArgument,
                   pipeline.status().ToString());
    return 0;
  }
  const size_t slice_bytes = upload.slice_bytes();
  MMT_FUZZ_CHECK(volume_bytes.size() % slice_bytes == 0, "the upload's size");
  for (size_t at = 0; at < volume_bytes.size(); at += slice_bytes) {
    const absl::Status s =
        (*pipeline)->AddSlice(mmt::SliceRef{reinterpret_cast<const uint8_t*>(volume_bytes.data()) + at, nullptr});
    if (!s.ok()) {
      MMT_FUZZ_CHECK(s.code() == absl::StatusCode::kInvalidArgument, s.ToString());
      return 0;
    }
  }
  if (const absl::Status s = (*pipeline)->Finish(); !s.ok()) {
    MMT_FUZZ_CHECK(s.code() == absl::StatusCode::kInvalidArgument, s.ToString());
    return 0;
  }
  mmt::MeshResult result;
  result.mesh_geometry = (*pipeline)->mesh_geometry();
  result.surface = std::move(sink.surface());
  result.volume = std::move(sink.volume());
  absl::StatusOr<mmt::RefinedMeshes> refined = mmt::RefineMeshes(job, context, &result);
  MMT_FUZZ_CHECK(refined.ok(), refined.status().ToString());
  return 0;
}
