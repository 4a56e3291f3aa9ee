// Damaged image files are refused, never read as if whole: every supported format and
// encoding, cut short at several points and with single bytes changed in its header, its data
// and its compression trailer; the message names the file and the bytes expected and found.
#include <bzlib.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/io/data_completeness.h"
#include "core/io/image_io.h"
#include "gtest/gtest.h"
#include "tests/test_support.h"

namespace mmt {
namespace {

constexpr int64_t kSide = 24;
constexpr int64_t kVoxels = kSide * kSide * kSide;

LabelVolume Volume() {
  // Random labels compress poorly, so every truncation point lands inside the voxel data.
  return testing::RandomVolume({kSide, kSide, kSide}, {0, 1, 2, 3, 4, 5, 6}, LabelType::kUint8, 11);
}

std::string Voxels(const LabelVolume& v) {
  return std::string(reinterpret_cast<const char*>(v.bytes().data()), v.bytes().size());
}

std::string Zlib(const std::string& raw) {
  uLongf n = compressBound(raw.size());
  std::string out(n, '\0');
  EXPECT_EQ(compress2(reinterpret_cast<Bytef*>(out.data()), &n,
                      reinterpret_cast<const Bytef*>(raw.data()), raw.size(), 6),
            Z_OK);
  out.resize(n);
  return out;
}

std::string Bzip2(const std::string& raw) {
  unsigned n = static_cast<unsigned>(raw.size() + raw.size() / 100 + 600);
  std::string out(n, '\0');
  std::string in = raw;
  EXPECT_EQ(BZ2_bzBuffToBuffCompress(out.data(), &n, in.data(), static_cast<unsigned>(in.size()), 9,
                                     0, 0),
            BZ_OK);
  out.resize(n);
  return out;
}

void Write(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// One way of storing the test volume: the file(s) written, and which of them holds the data.
struct Case {
  std::string name;    // for messages
  std::string path;    // what ReadLabelVolume is given
  std::string data;    // the file that holds the voxels (== path when attached)
  int64_t data_start;  // first byte of the voxel data (or of its compressed stream) in `data`
  bool compressed;
  bool gzip;  // a gzip stream: CRC-32 and ISIZE in its last 8 bytes
};

class DamagedInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("damaged_input");
    volume_ = Volume();
  }
  std::string P(const std::string& name) { return dir_ + "/" + name; }

  std::vector<Case> WriteAll() {
    std::vector<Case> cases;
    const std::string voxels = Voxels(volume_);
    // Written by ITK: .nii, .nii.gz (gzip), .nrrd (gzip), .mha (zlib), .mhd + .raw.
    for (const std::string ext : {"nii", "nii.gz", "nrrd", "mha", "mhd"}) {
      const std::string path = P("itk." + ext);
      EXPECT_TRUE(WriteLabelVolume(path, volume_).ok()) << path;
      Case c{"ITK ." + ext,
             path,
             path,
             0,
             ext != "nii" && ext != "mhd",
             ext == "nii.gz" || ext == "nrrd"};
      const std::string bytes = testing::ReadFileBytes(path);
      if (ext == "nii") c.data_start = 352;
      if (ext == "nii.gz") c.data_start = 0;
      if (ext == "nrrd") c.data_start = static_cast<int64_t>(bytes.find("\n\n") + 2);
      if (ext == "mha") c.data_start = static_cast<int64_t>(bytes.find("LOCAL\n") + 6);
      if (ext == "mhd") {
        c.data = P("itk.raw");
        c.data_start = 0;
      }
      cases.push_back(c);
    }
    const std::string nrrd =
        "NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: 24 24 24\nspacings: 1 1 1\n";
    Write(P("raw.nrrd"), nrrd + "encoding: raw\n\n" + voxels);
    cases.push_back({"NRRD raw", P("raw.nrrd"), P("raw.nrrd"),
                     static_cast<int64_t>(nrrd.size() + 15), false, false});
    Write(P("bz.nrrd"), nrrd + "encoding: bzip2\n\n" + Bzip2(voxels));
    cases.push_back({"NRRD bzip2", P("bz.nrrd"), P("bz.nrrd"),
                     static_cast<int64_t>(nrrd.size() + 17), true, false});
    Write(P("detached.nhdr"), nrrd + "encoding: gzip\ndata file: detached.raw.gz\n\n");
    {
      gzFile f = gzopen(P("detached.raw.gz").c_str(), "wb");
      gzwrite(f, voxels.data(), static_cast<unsigned>(voxels.size()));
      gzclose(f);
    }
    cases.push_back(
        {"NRRD detached gzip", P("detached.nhdr"), P("detached.raw.gz"), 0, true, true});
    const std::string mhd =
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nDimSize = 24 24 24\n"
        "ElementSpacing = 1 1 1\nElementType = MET_UCHAR\n";
    const std::string z = Zlib(voxels);
    Write(P("z.mhd"), mhd + "CompressedData = True\nCompressedDataSize = " +
                          std::to_string(z.size()) + "\nElementDataFile = z.zraw\n");
    Write(P("z.zraw"), z);
    cases.push_back({"MetaImage detached zlib", P("z.mhd"), P("z.zraw"), 0, true, false});
    Write(P("raw.mha"), mhd + "ElementDataFile = LOCAL\n" + voxels);
    cases.push_back({"MetaImage raw", P("raw.mha"), P("raw.mha"),
                     static_cast<int64_t>(mhd.size() + 24), false, false});
    return cases;
  }

  // The volume must come back whole, or be refused with a message naming `file`.
  void ExpectRefused(const Case& c, const std::string& what, bool names_bytes = true) {
    const absl::StatusOr<LabelVolume> read = ReadLabelVolume(c.path);
    ASSERT_FALSE(read.ok()) << c.name << ", " << what << ": read as if whole";
    EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument) << read.status();
    const std::string m(read.status().message());
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    if (names_bytes) {
      EXPECT_TRUE(absl::StrContains(m, "'" + c.data + "'")) << c.name << ", " << what << ": " << m;
      EXPECT_TRUE(absl::StrContains(m, "bytes") || absl::StrContains(m, "hex digits")) << m;
    }
  }

  std::string dir_;
  LabelVolume volume_ = Volume();
};

TEST_F(DamagedInput, IntactFilesReadWhole) {
  for (const Case& c : WriteAll()) {
    ASSERT_TRUE(CheckImageDataComplete(c.path).ok())
        << c.name << ": " << CheckImageDataComplete(c.path);
    const absl::StatusOr<LabelVolume> read = ReadLabelVolume(c.path);
    if (c.name == "NRRD bzip2") {  // ITK's NrrdIO has no bzip2: refused, after this check
      EXPECT_FALSE(read.ok());
      continue;
    }
    ASSERT_TRUE(read.ok()) << c.name << ": " << read.status();
    EXPECT_TRUE(testing::SameBytes(read->bytes(), volume_.bytes())) << c.name;
  }
}

TEST_F(DamagedInput, TruncatedFilesRefusedWithBytesExpectedAndFound) {
  for (const Case& c : WriteAll()) {
    const std::string whole = testing::ReadFileBytes(c.data);
    const int64_t n = static_cast<int64_t>(whole.size());
    const int64_t data = n - c.data_start;
    // In the data at a tenth, half and 90 %, and its last byte; for compressed streams also
    // inside the trailer (the checksum, and the length of gzip's).
    std::vector<int64_t> cuts = {c.data_start + data / 10, c.data_start + data / 2,
                                 c.data_start + data * 9 / 10, n - 1};
    if (c.compressed) cuts.insert(cuts.end(), {n - 2, n - 4, n - 5});
    for (const int64_t cut : cuts) {
      Write(c.data, whole.substr(0, cut));
      ExpectRefused(c, absl::StrCat("cut to ", cut, " of ", n, " bytes"));
    }
    // Cut inside the header or right after it: refused (by this check or by ITK).
    for (const int64_t cut : {c.data_start / 2, c.data_start}) {
      if (c.data != c.path && cut == 0) continue;
      Write(c.data, whole.substr(0, cut));
      ExpectRefused(c, absl::StrCat("cut to ", cut, " of ", n, " bytes"), /*names_bytes=*/false);
    }
    Write(c.data, whole);
  }
}

TEST_F(DamagedInput, ChangedBytesInCompressedStreamsRefused) {
  for (const Case& c : WriteAll()) {
    if (!c.compressed) continue;
    const std::string whole = testing::ReadFileBytes(c.data);
    const int64_t n = static_cast<int64_t>(whole.size());
    std::vector<int64_t> at;
    // gzip's own header (10 bytes: mtime, flags, OS) carries no check of its own; the first
    // compressed bytes, here also the NIfTI header's, and the data.
    const int64_t first = c.data_start + (c.gzip ? 10 : 2);
    at = {first, first + 40, c.data_start + (n - c.data_start) / 2, n - 12};
    for (int64_t t = 1; t <= (c.gzip ? 8 : 4); ++t) at.push_back(n - t);  // the trailer, every byte
    for (const int64_t p : at) {
      for (const unsigned char mask : {0x01, 0x80}) {
        std::string bad = whole;
        bad[p] = static_cast<char>(bad[p] ^ mask);
        Write(c.data, bad);
        ExpectRefused(c, absl::StrCat("byte ", p, " of ", n, " ^ ", int{mask}),
                      /*names_bytes=*/false);
      }
    }
    Write(c.data, whole);
  }
}

TEST_F(DamagedInput, HeaderPromisingMoreThanTheFileHolds) {
  // A changed size in a raw file's header: the data no longer covers it.
  const std::string voxels = Voxels(volume_);
  Write(P("big.nrrd"),
        "NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: 24 24 25\nencoding: raw\n\n" + voxels);
  Case nrrd{"NRRD", P("big.nrrd"), P("big.nrrd"), 0, false, false};
  ExpectRefused(nrrd, "sizes 24 24 25");
  const absl::Status s = CheckImageDataComplete(P("big.nrrd"));
  EXPECT_TRUE(absl::StrContains(s.message(), "14400 bytes of voxel data")) << s;
  EXPECT_TRUE(absl::StrContains(s.message(), "the file holds 13824")) << s;
  ASSERT_TRUE(WriteLabelVolume(P("v.nii"), volume_).ok());
  std::string nii = testing::ReadFileBytes(P("v.nii"));
  nii[46] = 25;  // dim[3]
  Write(P("v.nii"), nii);
  ExpectRefused({"NIfTI", P("v.nii"), P("v.nii"), 352, false, false}, "dim[3] 25");
  // A NIfTI .nii.gz whose stream is whole but holds fewer voxels than its header says.
  nii[46] = 24;
  std::string shorter = nii.substr(0, nii.size() - 100);
  gzFile f = gzopen(P("short.nii.gz").c_str(), "wb");
  gzwrite(f, shorter.data(), static_cast<unsigned>(shorter.size()));
  gzclose(f);
  const absl::Status g = CheckImageDataComplete(P("short.nii.gz"));
  EXPECT_TRUE(
      absl::StrContains(g.message(), absl::StrCat("decompresses to ", shorter.size(), " bytes")))
      << g;
  EXPECT_TRUE(absl::StrContains(g.message(), absl::StrCat("implies ", 352 + kVoxels))) << g;
}

}  // namespace
}  // namespace mmt
