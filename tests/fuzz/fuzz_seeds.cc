// Writes the seed corpora of the fuzz targets (checked in under tests/fuzz/corpus/):
//   fuzz_seeds DIR   ->  DIR/request_stream/seed_*, DIR/mesh/seed_*
// Request-stream seeds are well-formed uploads (every codec, several option sets) in the
// fuzzer's record format; mesh seeds are deterministic pseudo-random bytes.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "mmt/v1/mesh_service.pb.h"
#include "proto/request_messages.h"
#include "proto/slab_codec.h"

namespace {

void AddRecord(const google::protobuf::Message& m, std::string* out) {
  const std::string bytes = m.SerializeAsString();
  out->push_back(static_cast<char>(bytes.size() & 0xff));
  out->push_back(static_cast<char>(bytes.size() >> 8));
  *out += bytes;
}

void Write(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::filesystem::create_directories(dir / "request_stream");
  std::filesystem::create_directories(dir / "mesh");
  std::mt19937_64 rng(12345);
  const mmt::v1::Codec codecs[] = {mmt::v1::CODEC_NONE, mmt::v1::CODEC_DEFLATE, mmt::v1::CODEC_ZSTD};
  for (int seed = 0; seed < 16; ++seed) {
    mmt::VolumeRequest r;
    r.geometry.dims = {2 + seed % 4, 3 + seed % 3, 2 + seed % 5};
    r.geometry.spacing = {0.5, 0.5, 1.0};
    r.type = seed % 4 == 3 ? mmt::LabelType::kInt16 : mmt::LabelType::kUint8;
    r.codec = codecs[seed % 3];
    r.job.mesh.volume = seed % 2 == 1;
    r.job.mesh.pure_tets = seed % 4 == 1;
    if (seed % 5 == 2) r.job.smoothing.iterations = 2;
    if (seed % 6 == 4) r.job.simplify = mmt::SimplifyOptions{{0.5}};
    if (seed >= 12) {  // pieces of a scale-out run: the middle slices
      r.geometry.dims[2] = 5;
      r.job.smoothing.iterations = 0;
      r.job.simplify.reset();
      r.job.mesh.piece = mmt::SlicePiece{seed % 2, 5 - seed % 3};
    }
    std::string bytes;
    mmt::v1::MeshRequest header;
    *header.mutable_header() = mmt::MakeVolumeHeader(r);
    AddRecord(header, &bytes);
    const size_t slice = static_cast<size_t>(r.geometry.dims[0] * r.geometry.dims[1]) *
                         mmt::LabelTypeSize(r.type);
    const int64_t first = r.job.mesh.piece ? r.job.mesh.piece->first_slice : 0;
    const int64_t end = r.job.mesh.piece ? r.job.mesh.piece->end_slice : r.geometry.dims[2];
    for (int64_t k = first; k < end; k += 2) {
      const int64_t count = std::min<int64_t>(2, end - k);
      std::string raw(slice * count, '\0');
      for (size_t i = 0; i < raw.size(); i += mmt::LabelTypeSize(r.type)) raw[i] = static_cast<char>(rng() % 3);
      mmt::v1::MeshRequest m;
      m.mutable_slab()->set_first_slice(k);
      m.mutable_slab()->set_slice_count(static_cast<int32_t>(count));
      m.mutable_slab()->set_data(*mmt::CompressSlab(r.codec, raw));
      AddRecord(m, &bytes);
    }
    Write(dir / "request_stream" / ("seed_" + std::to_string(seed)), bytes);
  }
  for (int seed = 0; seed < 12; ++seed) {
    std::string bytes(64 + 48 * seed, '\0');
    for (char& c : bytes) c = static_cast<char>(rng());
    Write(dir / "mesh" / ("seed_" + std::to_string(seed)), bytes);
  }
  return 0;
}
