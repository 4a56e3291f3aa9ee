#include "proto/slab_codec.h"

#include <zlib.h>
#include <zstd.h>

#include "absl/strings/str_format.h"

namespace mmt {

absl::StatusOr<std::string> CompressSlab(v1::Codec codec, std::string_view raw) {
  std::string out;
  switch (codec) {
    case v1::CODEC_NONE:
      return std::string(raw);
    case v1::CODEC_ZSTD: {
      out.resize(ZSTD_compressBound(raw.size()));
      const size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 3);
      if (ZSTD_isError(n)) {
        return absl::InternalError(absl::StrFormat("zstd: %s", ZSTD_getErrorName(n)));
      }
      out.resize(n);
      return out;
    }
    case v1::CODEC_DEFLATE: {
      uLongf n = compressBound(raw.size());
      out.resize(n);
      if (compress2(reinterpret_cast<Bytef*>(out.data()), &n,
                    reinterpret_cast<const Bytef*>(raw.data()), raw.size(), 6) != Z_OK) {
        return absl::InternalError("deflate: compression failed");
      }
      out.resize(n);
      return out;
    }
    default:
      return absl::InvalidArgumentError(absl::StrFormat("unknown codec %d", static_cast<int>(codec)));
  }
}

absl::Status DecompressSlab(v1::Codec codec, std::string_view data, size_t expected_bytes,
                            std::string* out) {
  out->resize(expected_bytes);
  switch (codec) {
    case v1::CODEC_NONE:
      if (data.size() != expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab holds %d bytes, its slices need %d", data.size(), expected_bytes));
      }
      out->assign(data);
      return absl::OkStatus();
    case v1::CODEC_ZSTD: {
      const unsigned long long size = ZSTD_getFrameContentSize(data.data(), data.size());
      if (size == ZSTD_CONTENTSIZE_ERROR) {
        return absl::InvalidArgumentError("slab data is not a zstd frame");
      }
      if (size != ZSTD_CONTENTSIZE_UNKNOWN && size != expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab decompresses (zstd) to %d bytes, its slices need %d", size, expected_bytes));
      }
      const size_t n = ZSTD_decompress(out->data(), out->size(), data.data(), data.size());
      if (ZSTD_isError(n)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("slab data is corrupt (zstd: %s)", ZSTD_getErrorName(n)));
      }
      if (n != expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab decompresses (zstd) to %d bytes, its slices need %d", n, expected_bytes));
      }
      return absl::OkStatus();
    }
    case v1::CODEC_DEFLATE: {
      uLongf n = expected_bytes;
      const int r = uncompress(reinterpret_cast<Bytef*>(out->data()), &n,
                               reinterpret_cast<const Bytef*>(data.data()), data.size());
      if (r == Z_BUF_ERROR && n == expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab decompresses (deflate) to more than the %d bytes its slices need", expected_bytes));
      }
      if (r != Z_OK) return absl::InvalidArgumentError("slab data is corrupt (deflate)");
      if (n != expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab decompresses (deflate) to %d bytes, its slices need %d", n, expected_bytes));
      }
      return absl::OkStatus();
    }
    default:
      return absl::InvalidArgumentError(absl::StrFormat("unknown codec %d", static_cast<int>(codec)));
  }
}

}  // namespace mmt
