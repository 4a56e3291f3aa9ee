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
      // With a content checksum (4 bytes), so that the server can tell a changed byte.
      out.resize(ZSTD_compressBound(raw.size()));
      ZSTD_CCtx* context = ZSTD_createCCtx();
      if (context == nullptr) return absl::ResourceExhaustedError("zstd: out of memory");
      ZSTD_CCtx_setParameter(context, ZSTD_c_compressionLevel, 3);
      ZSTD_CCtx_setParameter(context, ZSTD_c_checksumFlag, 1);
      const size_t n = ZSTD_compress2(context, out.data(), out.size(), raw.data(), raw.size());
      ZSTD_freeCCtx(context);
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
      return absl::InvalidArgumentError(
          absl::StrFormat("unknown codec %d", static_cast<int>(codec)));
  }
}

absl::Status DecompressSlab(v1::Codec codec, std::string_view data, size_t expected_bytes,
                            std::string* out) {
  out->resize(expected_bytes);
  switch (codec) {
    case v1::CODEC_NONE:
      if (data.size() != expected_bytes) {
        return absl::InvalidArgumentError(absl::StrFormat("slab holds %d bytes, its slices need %d",
                                                          data.size(), expected_bytes));
      }
      out->assign(data);
      return absl::OkStatus();
    case v1::CODEC_ZSTD: {
      // One frame, whole: its compressed size is found from its own block headers, so a frame
      // cut short is told apart from a corrupt one; a content checksum, when the frame has one
      // (mmt's clients write it), is verified by ZSTD_decompress.
      const size_t frame = ZSTD_findFrameCompressedSize(data.data(), data.size());
      if (ZSTD_isError(frame)) {
        const unsigned long long size = ZSTD_getFrameContentSize(data.data(), data.size());
        if (size == ZSTD_CONTENTSIZE_ERROR) {
          return absl::InvalidArgumentError(
              absl::StrFormat("slab data (%d bytes) is not a zstd frame", data.size()));
        }
        return absl::InvalidArgumentError(
            absl::StrFormat("slab's zstd frame is cut short or corrupt after %d bytes (zstd: %s)",
                            data.size(), ZSTD_getErrorName(frame)));
      }
      if (frame != data.size()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("slab holds %d bytes after its zstd frame of %d: a slab is one frame",
                            data.size() - frame, frame));
      }
      const unsigned long long size = ZSTD_getFrameContentSize(data.data(), data.size());
      if (size != ZSTD_CONTENTSIZE_UNKNOWN && size != ZSTD_CONTENTSIZE_ERROR &&
          size != expected_bytes) {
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
      // zlib format: a deflate stream, then its Adler-32 checksum (4 bytes). Inflated into the
      // slab's own size; one byte more tells "too much data" from "stream not ended".
      z_stream z{};
      if (inflateInit(&z) != Z_OK) return absl::ResourceExhaustedError("deflate: out of memory");
      z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
      z.avail_in = static_cast<uInt>(data.size());
      z.next_out = reinterpret_cast<Bytef*>(out->data());
      z.avail_out = static_cast<uInt>(expected_bytes);
      int r = inflate(&z, Z_FINISH);
      unsigned char extra = 0;
      if (r != Z_STREAM_END && r != Z_DATA_ERROR && z.avail_out == 0 && z.avail_in > 0) {
        z.next_out = &extra;
        z.avail_out = 1;
        r = inflate(&z, Z_FINISH);
      }
      const uint64_t produced = z.total_out;
      const size_t left = z.avail_in;
      const std::string reason = z.msg != nullptr ? z.msg : "";
      inflateEnd(&z);
      if (r == Z_DATA_ERROR || r == Z_NEED_DICT) {
        if (reason == "incorrect data check") {
          return absl::InvalidArgumentError(absl::StrFormat(
              "slab's deflate data does not match its Adler-32 checksum (%d bytes decompressed)",
              produced));
        }
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab data is corrupt (deflate: %s) after %d of %d bytes decompressed",
            reason.empty() ? "needs a preset dictionary" : reason, produced, expected_bytes));
      }
      if (produced > expected_bytes) {
        return absl::InvalidArgumentError(
            absl::StrFormat("slab decompresses (deflate) to more than the %d bytes its slices need",
                            expected_bytes));
      }
      if (r != Z_STREAM_END) {
        return absl::InvalidArgumentError(
            produced == expected_bytes
                ? absl::StrFormat("slab's deflate stream ends without its end mark or Adler-32 "
                                  "checksum tail (all %d bytes decompressed from %d): cut short",
                                  produced, data.size())
                : absl::StrFormat("slab's deflate stream is cut short: %d of the %d bytes its "
                                  "slices need decompressed from %d",
                                  produced, expected_bytes, data.size()));
      }
      if (left > 0) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "slab holds %d bytes after its deflate stream: a slab is one zlib stream", left));
      }
      if (produced != expected_bytes) {
        return absl::InvalidArgumentError(
            absl::StrFormat("slab decompresses (deflate) to %d bytes, its slices need %d", produced,
                            expected_bytes));
      }
      return absl::OkStatus();
    }
    default:
      return absl::InvalidArgumentError(
          absl::StrFormat("unknown codec %d", static_cast<int>(codec)));
  }
}

}  // namespace mmt
