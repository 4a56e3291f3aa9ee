#include "core/io/data_completeness.h"

#include <bzlib.h>
#include <zlib.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"

namespace mmt {
namespace {

// How the voxel data is stored after its offset.
enum class Encoding { kRaw, kDeflate /* gzip or zlib wrapper */, kBzip2, kHex, kAscii };

// Where a header says its voxel data is, and how much there must be.
struct DataSpec {
  std::string file;       // the file that holds the data
  int64_t offset = 0;     // bytes before the data, before decoding
  int64_t line_skip = 0;  // NRRD: lines skipped after `offset`, before decoding
  bool at_end = false;  // raw data ends where the file ends (NRRD byte skip -1, MHD HeaderSize -1)
  Encoding encoding = Encoding::kRaw;
  int64_t expected = 0;  // bytes after decoding (values, for ascii)
};

constexpr int64_t kChunk = 1 << 20;  // read and inflate in pieces of 1 MiB

// Decompressed data far beyond what the header implies is refused as soon as it is seen (a
// damaged length, or a decompression bomb): more than twice the promise and 1 MiB.
int64_t Excess(int64_t expected) {
  return expected > (int64_t{1} << 61) ? expected : 2 * expected + (1 << 20);
}

absl::Status TooMuch(const std::string& file, const char* kind, int64_t produced,
                     int64_t expected) {
  return absl::InvalidArgumentError(absl::StrFormat(
      "'%s' is damaged: its %s stream decompresses to more than %d bytes, its header implies %d",
      file, kind, produced, expected));
}

struct FileCloser {
  void operator()(FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<FILE, FileCloser>;

// a * b, or nullopt when it overflows int64 (such a header is left to the reader).
std::optional<int64_t> Multiply(int64_t a, int64_t b) {
  int64_t p;
  if (a < 0 || b < 0 || __builtin_mul_overflow(a, b, &p)) return std::nullopt;
  return p;
}

int64_t FileSize(const std::string& path) {
  std::error_code ec;
  const uintmax_t n = std::filesystem::file_size(path, ec);
  return ec ? -1 : static_cast<int64_t>(n);
}

absl::Status Damaged(const std::string& file, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrFormat("'%s' is damaged: %s", file, what));
}

absl::Status CheckRaw(const DataSpec& d, int64_t start, int64_t size) {
  const int64_t held = d.at_end ? size : std::max<int64_t>(0, size - start);
  if (held >= d.expected) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat(
      "'%s' is truncated: its header implies %d bytes of voxel data from byte %d, the file holds "
      "%d (%d missing)",
      d.file, d.expected, start, held, d.expected - held));
}

// Inflates every gzip member (or the one zlib stream) from the file's current position to its
// end, counting the output; zlib itself checks CRC-32 and ISIZE (gzip) or Adler-32 (zlib).
absl::Status CheckDeflate(const DataSpec& d, FILE* f, int64_t start) {
  std::vector<unsigned char> in(kChunk), out(kChunk);
  z_stream z{};
  if (inflateInit2(&z, 15 + 32) != Z_OK) return absl::ResourceExhaustedError("zlib: out of memory");
  int64_t read = 0, produced = 0;
  bool ended = false, gzip = false, first = true;
  for (;;) {
    if (z.avail_in == 0) {
      const size_t n = std::fread(in.data(), 1, in.size(), f);
      if (n == 0) break;
      read += static_cast<int64_t>(n);
      z.next_in = in.data();
      z.avail_in = static_cast<uInt>(n);
    }
    if (first) {
      gzip = z.next_in[0] == 0x1f;
      first = false;
    }
    if (ended) {
      // Past a complete stream: another gzip member may follow; anything else is ignored, as
      // gzip itself does (zero padding).
      if (!gzip || z.next_in[0] != 0x1f) break;
      inflateReset(&z);
      ended = false;
    }
    z.next_out = out.data();
    z.avail_out = static_cast<uInt>(out.size());
    const int r = inflate(&z, Z_NO_FLUSH);
    produced += static_cast<int64_t>(out.size() - z.avail_out);
    if (produced > Excess(d.expected)) {
      inflateEnd(&z);
      return TooMuch(d.file, gzip ? "gzip" : "zlib", produced, d.expected);
    }
    if (r == Z_STREAM_END) {
      ended = true;
      continue;
    }
    if (r == Z_OK || (r == Z_BUF_ERROR && z.avail_in == 0)) continue;
    const std::string reason = z.msg != nullptr ? z.msg : "corrupt stream";
    const int64_t at = read - z.avail_in;
    inflateEnd(&z);
    std::string what = reason;
    if (reason == "incorrect data check") {
      what = gzip ? "its gzip CRC-32 does not match the data (a changed byte)"
                  : "its zlib Adler-32 does not match the data (a changed byte)";
    } else if (reason == "incorrect length check") {
      what = "its gzip length trailer (ISIZE) does not match the data";
    } else {
      what = absl::StrFormat("its %s data is corrupt (%s)", gzip ? "gzip" : "zlib", reason);
    }
    return Damaged(d.file, absl::StrFormat("%s at compressed byte %d (%d bytes decompressed "
                                           "by then; its header implies %d)",
                                           what, start + at, produced, d.expected));
  }
  inflateEnd(&z);
  const char* kind = gzip ? "gzip" : "zlib";
  if (!ended) {
    return Damaged(
        d.file,
        absl::StrFormat("its %s stream stops after %d compressed bytes, before its end "
                        "(cut short%s): %d of the %d bytes its header implies "
                        "decompressed",
                        kind, read, produced >= d.expected ? ", checksum trailer missing" : "",
                        produced, d.expected));
  }
  if (produced < d.expected) {
    return absl::InvalidArgumentError(
        absl::StrFormat("'%s' is incomplete: its %s stream decompresses to %d bytes, its header "
                        "implies %d (%d missing)",
                        d.file, kind, produced, d.expected, d.expected - produced));
  }
  return absl::OkStatus();
}

// The same for bzip2 (concatenated streams too); libbz2 checks each block's and the stream's CRC.
absl::Status CheckBzip2(const DataSpec& d, FILE* f, int64_t start) {
  std::vector<char> in(kChunk), out(kChunk);
  bz_stream b{};
  if (BZ2_bzDecompressInit(&b, 0, 0) != BZ_OK)
    return absl::ResourceExhaustedError("bzip2: out of memory");
  int64_t read = 0, produced = 0;
  bool ended = false;
  for (;;) {
    if (b.avail_in == 0) {
      const size_t n = std::fread(in.data(), 1, in.size(), f);
      if (n == 0) break;
      read += static_cast<int64_t>(n);
      b.next_in = in.data();
      b.avail_in = static_cast<unsigned>(n);
    }
    if (ended) {
      if (b.next_in[0] != 'B') break;
      BZ2_bzDecompressEnd(&b);
      char* next = b.next_in;
      const unsigned avail = b.avail_in;
      b = bz_stream{};
      if (BZ2_bzDecompressInit(&b, 0, 0) != BZ_OK)
        return absl::ResourceExhaustedError("bzip2: out of memory");
      b.next_in = next;
      b.avail_in = avail;
      ended = false;
    }
    b.next_out = out.data();
    b.avail_out = static_cast<unsigned>(out.size());
    const int r = BZ2_bzDecompress(&b);
    produced += static_cast<int64_t>(out.size() - b.avail_out);
    if (produced > Excess(d.expected)) {
      BZ2_bzDecompressEnd(&b);
      return TooMuch(d.file, "bzip2", produced, d.expected);
    }
    if (r == BZ_STREAM_END) {
      ended = true;
      continue;
    }
    if (r == BZ_OK) continue;
    const int64_t at = read - b.avail_in;
    BZ2_bzDecompressEnd(&b);
    const char* what = r == BZ_DATA_ERROR ? "its bzip2 CRC does not match the data (a changed byte)"
                       : r == BZ_DATA_ERROR_MAGIC
                           ? "its bzip2 data does not start with a bzip2 signature"
                           : "its bzip2 data is corrupt";
    return Damaged(d.file, absl::StrFormat("%s at compressed byte %d (%d bytes decompressed "
                                           "by then; its header implies %d)",
                                           what, start + at, produced, d.expected));
  }
  BZ2_bzDecompressEnd(&b);
  if (!ended) {
    return Damaged(d.file, absl::StrFormat("its bzip2 stream stops after %d compressed bytes, "
                                           "before its end (cut short): %d of the %d bytes its "
                                           "header implies decompressed",
                                           read, produced, d.expected));
  }
  if (produced < d.expected) {
    return absl::InvalidArgumentError(
        absl::StrFormat("'%s' is incomplete: its bzip2 stream decompresses to %d bytes, its "
                        "header implies %d (%d missing)",
                        d.file, produced, d.expected, d.expected - produced));
  }
  return absl::OkStatus();
}

// Text encodings: hex digits (two a byte) or whitespace-separated values.
absl::Status CheckText(const DataSpec& d, FILE* f) {
  int64_t count = 0;
  bool in_token = false;
  for (int c; (c = std::getc(f)) != EOF;) {
    if (d.encoding == Encoding::kHex) {
      count += std::isxdigit(c) != 0;
    } else {
      const bool space = std::isspace(c) != 0 || c == ',';
      if (!space && !in_token) ++count;
      in_token = !space;
    }
  }
  const bool hex = d.encoding == Encoding::kHex;
  const int64_t expected = hex ? d.expected * 2 : d.expected;
  if (count >= expected) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrFormat("'%s' is truncated: its header implies %d %s, the file holds %d", d.file,
                      expected, hex ? "hex digits of voxel data" : "voxel values", count));
}

absl::Status CheckData(const DataSpec& d) {
  const int64_t size = FileSize(d.file);
  if (size < 0) {
    return absl::NotFoundError(absl::StrFormat("cannot read '%s', the header's data file", d.file));
  }
  File f(std::fopen(d.file.c_str(), "rb"));
  if (f == nullptr) return absl::NotFoundError(absl::StrFormat("cannot open '%s'", d.file));
  int64_t start = d.at_end ? 0 : std::min(d.offset, size);
  if (std::fseek(f.get(), static_cast<long>(start), SEEK_SET) != 0) start = size;
  for (int64_t l = 0; l < d.line_skip; ++l) {
    int c;
    while ((c = std::getc(f.get())) != EOF && c != '\n') {
    }
    if (c == EOF) break;
  }
  start = std::ftell(f.get());
  switch (d.encoding) {
    case Encoding::kRaw:
      return CheckRaw(d, start, size);
    case Encoding::kDeflate:
      return CheckDeflate(d, f.get(), start);
    case Encoding::kBzip2:
      return CheckBzip2(d, f.get(), start);
    case Encoding::kHex:
    case Encoding::kAscii:
      return CheckText(d, f.get());
  }
  return absl::OkStatus();
}

// ---- NIfTI-1 and -2: a binary header, then (after vox_offset) the voxels; .nii.gz holds both
// in one gzip stream.

template <typename T>
T Load(const unsigned char* p, bool swap) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  if (swap) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    std::memcpy(&v, b, sizeof(T));
  }
  return v;
}

std::optional<DataSpec> NiftiSpec(const std::string& path) {
  const bool gz = absl::EndsWithIgnoreCase(path, ".gz");
  unsigned char h[540] = {};
  int n = 0;
  if (gz) {
    // The first bytes of the stream, as far as they decompress (gzread would refuse a small
    // file whole on a trailer mismatch, before this check could say so).
    File f(std::fopen(path.c_str(), "rb"));
    if (f == nullptr) return std::nullopt;
    std::vector<unsigned char> in(4096);
    z_stream z{};
    if (inflateInit2(&z, 15 + 32) != Z_OK) return std::nullopt;
    z.next_out = h;
    z.avail_out = sizeof(h);
    for (int r = Z_OK; r == Z_OK && z.avail_out > 0;) {
      if (z.avail_in == 0) {
        const size_t got = std::fread(in.data(), 1, in.size(), f.get());
        if (got == 0) break;
        z.next_in = in.data();
        z.avail_in = static_cast<uInt>(got);
      }
      r = inflate(&z, Z_NO_FLUSH);
    }
    n = static_cast<int>(sizeof(h) - z.avail_out);
    inflateEnd(&z);
  } else {
    File f(std::fopen(path.c_str(), "rb"));
    if (f == nullptr) return std::nullopt;
    n = static_cast<int>(std::fread(h, 1, sizeof(h), f.get()));
  }
  if (n < 348) return std::nullopt;  // no whole header: the reader refuses it
  int32_t sizeof_hdr;
  std::memcpy(&sizeof_hdr, h, 4);
  const bool swap = sizeof_hdr == 0x5C010000 || sizeof_hdr == 0x1C020000;
  if (swap) sizeof_hdr = Load<int32_t>(h, true);
  int64_t rank, bitpix, offset;
  int64_t dims[8];
  if (sizeof_hdr == 348) {
    rank = Load<int16_t>(h + 40, swap);
    for (int i = 1; i < 8; ++i) dims[i] = Load<int16_t>(h + 40 + 2 * i, swap);
    bitpix = Load<int16_t>(h + 72, swap);
    const float v = Load<float>(h + 108, swap);
    if (!std::isfinite(v) || v < 0 || v > 1e15f) return std::nullopt;
    offset = std::max<int64_t>(static_cast<int64_t>(v), 352);
  } else if (sizeof_hdr == 540 && n >= 540) {
    bitpix = Load<int16_t>(h + 14, swap);
    rank = Load<int64_t>(h + 16, swap);
    for (int i = 1; i < 8; ++i) dims[i] = Load<int64_t>(h + 16 + 8 * i, swap);
    offset = std::max<int64_t>(Load<int64_t>(h + 168, swap), 544);
  } else {
    return std::nullopt;
  }
  if (rank < 1 || rank > 7 || bitpix <= 0 || bitpix % 8 != 0) return std::nullopt;
  std::optional<int64_t> bytes = bitpix / 8;
  for (int i = 1; i <= rank && bytes; ++i) {
    if (dims[i] <= 0) return std::nullopt;
    bytes = Multiply(*bytes, dims[i]);
  }
  if (!bytes || *bytes > std::numeric_limits<int64_t>::max() - offset) return std::nullopt;
  DataSpec d;
  d.file = path;
  if (gz) {  // one stream: header, extensions and voxels
    d.encoding = Encoding::kDeflate;
    d.expected = offset + *bytes;
  } else {
    d.offset = offset;
    d.expected = *bytes;
  }
  return d;
}

// ---- NRRD and MetaImage: text headers.

std::string DataFilePath(const std::string& header, const std::string& name) {
  if (!name.empty() && name[0] == '/') return name;
  return (std::filesystem::path(header).parent_path() / name).string();
}

std::optional<int64_t> NrrdTypeSize(std::string t) {
  t = absl::AsciiStrToLower(t);
  if (t == "block") return std::nullopt;
  if (absl::StrContains(t, "char") || absl::StrContains(t, "int8")) return 1;
  if (absl::StrContains(t, "short") || absl::StrContains(t, "int16")) return 2;
  if (absl::StrContains(t, "long") || absl::StrContains(t, "int64")) return 8;
  if (absl::StrContains(t, "double")) return 8;
  if (absl::StrContains(t, "int") || t == "float") return 4;
  return std::nullopt;
}

std::optional<int64_t> Product(absl::string_view sizes, int64_t element) {
  std::optional<int64_t> bytes = element;
  int count = 0;
  for (absl::string_view token :
       absl::StrSplit(sizes, absl::ByAnyChar(" \t"), absl::SkipWhitespace())) {
    int64_t s;
    if (!absl::SimpleAtoi(token, &s) || s <= 0) return std::nullopt;
    bytes = Multiply(bytes.value_or(-1), s);
    if (!bytes) return std::nullopt;
    ++count;
  }
  if (count == 0) return std::nullopt;
  return bytes;
}

constexpr int kMaxHeaderLines = 10000;

std::optional<DataSpec> NrrdSpec(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || !absl::StartsWith(line, "NRRD")) return std::nullopt;
  std::string type, sizes, encoding = "raw", data_file;
  int64_t line_skip = 0, byte_skip = 0;
  bool blank = false;
  for (int lines = 0; lines < kMaxHeaderLines && std::getline(in, line); ++lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      blank = true;
      break;
    }
    if (line[0] == '#' || absl::StrContains(line, ":=")) continue;
    const size_t colon = line.find(": ");
    if (colon == std::string::npos) continue;
    const std::string key = absl::AsciiStrToLower(line.substr(0, colon));
    const std::string value(absl::StripAsciiWhitespace(line.substr(colon + 2)));
    if (key == "type") type = value;
    if (key == "sizes") sizes = value;
    if (key == "encoding") encoding = absl::AsciiStrToLower(value);
    if (key == "data file" || key == "datafile") data_file = value;
    if ((key == "line skip" || key == "lineskip") && !absl::SimpleAtoi(value, &line_skip))
      return std::nullopt;
    if ((key == "byte skip" || key == "byteskip") && !absl::SimpleAtoi(value, &byte_skip))
      return std::nullopt;
  }
  const std::optional<int64_t> element = NrrdTypeSize(type);
  if (!element) return std::nullopt;
  const std::optional<int64_t> bytes = Product(sizes, *element);
  if (!bytes || line_skip < 0 || byte_skip < -1) return std::nullopt;
  DataSpec d;
  d.line_skip = line_skip;
  if (encoding == "raw") {
    d.encoding = Encoding::kRaw;
  } else if (encoding == "gzip" || encoding == "gz") {
    d.encoding = Encoding::kDeflate;
  } else if (encoding == "bzip2" || encoding == "bz2") {
    d.encoding = Encoding::kBzip2;
  } else if (encoding == "hex") {
    d.encoding = Encoding::kHex;
  } else if (encoding == "ascii" || encoding == "text" || encoding == "txt") {
    d.encoding = Encoding::kAscii;
  } else {
    return std::nullopt;
  }
  d.expected = d.encoding == Encoding::kAscii ? *bytes / *element : *bytes;
  if (d.encoding == Encoding::kRaw && byte_skip == -1) {
    d.at_end = true;
  } else if (byte_skip > 0) {
    if (d.encoding == Encoding::kRaw) {
      d.offset += byte_skip;
    } else if (d.encoding != Encoding::kAscii && d.encoding != Encoding::kHex) {
      d.expected += byte_skip;  // skipped in the decompressed data
    }
  }
  if (data_file.empty()) {
    if (!blank) return std::nullopt;  // the header itself is cut short: the reader refuses it
    d.file = path;
    d.offset += static_cast<int64_t>(in.tellg());
  } else {
    // Several data files ("LIST", or a name format with a range): left to the reader.
    if (data_file == "LIST" || absl::StrContains(data_file, "%") ||
        absl::StrContains(data_file, " ")) {
      return std::nullopt;
    }
    d.file = DataFilePath(path, data_file);
  }
  return d;
}

std::optional<int64_t> MetaTypeSize(const std::string& t) {
  static const std::pair<const char*, int64_t> kSizes[] = {
      {"MET_CHAR", 1},      {"MET_UCHAR", 1},      {"MET_SHORT", 2}, {"MET_USHORT", 2},
      {"MET_INT", 4},       {"MET_UINT", 4},       {"MET_LONG", 4},  {"MET_ULONG", 4},
      {"MET_LONG_LONG", 8}, {"MET_ULONG_LONG", 8}, {"MET_FLOAT", 4}, {"MET_DOUBLE", 8}};
  for (const auto& [name, size] : kSizes) {
    if (t == name) return size;
  }
  return std::nullopt;
}

std::optional<DataSpec> MetaImageSpec(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line, type, dims, data_file;
  int64_t channels = 1, header_size = 0;
  bool compressed = false, binary = true, found = false;
  for (int lines = 0; lines < kMaxHeaderLines && std::getline(in, line); ++lines) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key(absl::StripAsciiWhitespace(line.substr(0, eq)));
    const std::string value(absl::StripAsciiWhitespace(line.substr(eq + 1)));
    const bool yes = absl::EqualsIgnoreCase(value, "true") || value == "1";
    if (absl::EqualsIgnoreCase(key, "DimSize")) dims = value;
    if (absl::EqualsIgnoreCase(key, "ElementType")) type = value;
    if (absl::EqualsIgnoreCase(key, "ElementNumberOfChannels") &&
        !absl::SimpleAtoi(value, &channels)) {
      return std::nullopt;
    }
    if (absl::EqualsIgnoreCase(key, "CompressedData")) compressed = yes;
    if (absl::EqualsIgnoreCase(key, "BinaryData")) binary = yes;
    if (absl::EqualsIgnoreCase(key, "HeaderSize") && !absl::SimpleAtoi(value, &header_size)) {
      return std::nullopt;
    }
    if (absl::EqualsIgnoreCase(key, "ElementDataFile")) {
      data_file = value;
      found = true;
      break;
    }
  }
  const std::optional<int64_t> element = MetaTypeSize(type);
  if (!found || !element || channels < 1 || header_size < -1) return std::nullopt;
  const std::optional<int64_t> bytes = Product(dims, *element * channels);
  if (!bytes) return std::nullopt;
  DataSpec d;
  d.expected = *bytes;
  if (compressed) {
    d.encoding = Encoding::kDeflate;
  } else if (!binary) {
    d.encoding = Encoding::kAscii;
    d.expected = *bytes / *element;
  }
  if (absl::EqualsIgnoreCase(data_file, "LOCAL")) {
    d.file = path;
    d.offset = static_cast<int64_t>(in.tellg());
    if (d.offset < 0) d.offset = FileSize(path);  // the header ends the file: no data
  } else {
    if (absl::EqualsIgnoreCase(data_file, "LIST") || absl::StrContains(data_file, "%") ||
        absl::StrContains(data_file, " ")) {
      return std::nullopt;
    }
    d.file = DataFilePath(path, data_file);
    if (header_size == -1 && !compressed) {
      d.at_end = true;
    } else if (header_size > 0 && !compressed) {
      d.offset = header_size;
    }
  }
  return d;
}

}  // namespace

absl::Status CheckImageDataComplete(const std::string& path) {
  std::optional<DataSpec> spec;
  if (absl::EndsWithIgnoreCase(path, ".nii") || absl::EndsWithIgnoreCase(path, ".nii.gz")) {
    spec = NiftiSpec(path);
    if (!spec && absl::EndsWithIgnoreCase(path, ".gz")) {
      // No header to be read: the gzip stream itself may say why (cut short, corrupt).
      DataSpec d;
      d.file = path;
      d.encoding = Encoding::kDeflate;
      spec = d;
    }
  } else if (absl::EndsWithIgnoreCase(path, ".nrrd") || absl::EndsWithIgnoreCase(path, ".nhdr")) {
    spec = NrrdSpec(path);
  } else if (absl::EndsWithIgnoreCase(path, ".mha") || absl::EndsWithIgnoreCase(path, ".mhd")) {
    spec = MetaImageSpec(path);
  }
  if (!spec) return absl::OkStatus();
  return CheckData(*spec);
}

}  // namespace mmt
