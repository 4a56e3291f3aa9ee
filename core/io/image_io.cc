#include "core/io/image_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <mutex>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/io/atomic_file.h"
#include "core/io/data_completeness.h"
#include "core/io/spacing_guard.h"
#include "itkImageIOBase.h"
#include "itkImageIOFactory.h"
#include "itkMetaImageIOFactory.h"
#include "itkNiftiImageIOFactory.h"
#include "itkNrrdImageIOFactory.h"

namespace mmt {
namespace {

void RegisterImageFormats() {
  static std::once_flag once;
  std::call_once(once, [] {
    itk::NiftiImageIOFactory::RegisterOneFactory();
    itk::NrrdImageIOFactory::RegisterOneFactory();
    itk::MetaImageIOFactory::RegisterOneFactory();
  });
}

bool HasImageExtension(const std::string& path) {
  for (const char* ext : {".nii", ".nii.gz", ".nrrd", ".nhdr", ".mha", ".mhd"}) {
    if (absl::EndsWithIgnoreCase(path, ext)) return true;
  }
  return false;
}

// ITK messages span several lines (file, line, description); keep the description.
std::string ItkMessage(const itk::ExceptionObject& e) {
  std::string m = e.GetDescription();
  std::replace(m.begin(), m.end(), '\n', ' ');
  while (!m.empty() && m.back() == ' ') m.pop_back();
  return m;
}

using Component = itk::IOComponentEnum;

// Collects what the image libraries print to stderr (MetaIO, niftilib and teem print their own
// diagnostics) so that the user sees one line from mmt; the text becomes the error's reason.
class StderrCapture {
 public:
  StderrCapture() {
    std::fflush(stderr);
    std::cerr.flush();
    char name[] = "/tmp/mmt-stderr-XXXXXX";
    file_ = mkstemp(name);
    if (file_ < 0) return;
    unlink(name);
    saved_ = dup(STDERR_FILENO);
    dup2(file_, STDERR_FILENO);
  }
  ~StderrCapture() { Restore(); }
  // Restores stderr and returns the first non-empty line printed meanwhile.
  std::string Restore() {
    if (saved_ < 0) return "";
    std::fflush(stderr);
    std::cerr.flush();
    dup2(saved_, STDERR_FILENO);
    close(saved_);
    saved_ = -1;
    std::string text(4096, '\0');
    const ssize_t n = pread(file_, text.data(), text.size(), 0);
    close(file_);
    text.resize(n > 0 ? n : 0);
    for (absl::string_view line : absl::StrSplit(text, '\n')) {
      if (!absl::StripAsciiWhitespace(line).empty()) return std::string(absl::StripAsciiWhitespace(line));
    }
    return "";
  }

 private:
  int file_ = -1;
  int saved_ = -1;
};

template <typename S, typename D>
void Convert(const std::vector<char>& raw, size_t n, LabelVolume* out) {
  const S* src = reinterpret_cast<const S*>(raw.data());
  D* dst = reinterpret_cast<D*>(out->mutable_bytes().data());
  for (size_t v = 0; v < n; ++v) dst[v] = static_cast<D>(src[v]);
}

// Range of values in a buffer of S; for floating types also the first non-whole value.
template <typename S>
absl::Status ScanValues(const std::vector<char>& raw, size_t n, const std::string& path,
                        const std::array<int64_t, 3>& dims, double* lo, double* hi) {
  const S* src = reinterpret_cast<const S*>(raw.data());
  double a = std::numeric_limits<double>::infinity(), b = -a;
  for (size_t v = 0; v < n; ++v) {
    const double x = static_cast<double>(src[v]);
    if constexpr (std::is_floating_point_v<S>) {
      if (!std::isfinite(x) || x != std::floor(x)) {
        const int64_t i = v % dims[0], j = (v / dims[0]) % dims[1], k = v / (dims[0] * dims[1]);
        return absl::InvalidArgumentError(absl::StrFormat(
            "'%s' holds %g at voxel (%d, %d, %d): a label image must hold whole numbers", path, x,
            i, j, k));
      }
    }
    a = std::min(a, x);
    b = std::max(b, x);
  }
  *lo = a;
  *hi = b;
  return absl::OkStatus();
}

template <typename S>
absl::StatusOr<LabelVolume> ToLabels(const std::vector<char>& raw, const VolumeGeometry& g,
                                     const std::string& path, bool keep_type) {
  const size_t n = static_cast<size_t>(g.voxel_count());
  double lo = 0, hi = 0;
  if (absl::Status s = ScanValues<S>(raw, n, path, g.dims, &lo, &hi); !s.ok()) return s;
  LabelType type;
  if constexpr (std::is_same_v<S, uint8_t>) {
    type = LabelType::kUint8;
  } else if constexpr (std::is_same_v<S, uint16_t>) {
    type = LabelType::kUint16;
  } else if constexpr (std::is_same_v<S, int16_t> || std::is_same_v<S, int8_t>) {
    type = LabelType::kInt16;
  } else {
    if (lo < std::numeric_limits<int32_t>::min() || hi > std::numeric_limits<int32_t>::max()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "'%s' holds labels from %.0f to %.0f: labels must fit a 32-bit signed integer", path, lo,
          hi));
    }
    type = LabelType::kInt32;
    if (!keep_type) {  // floating point: the smallest type that holds every label
      if (lo >= 0 && hi <= 255) {
        type = LabelType::kUint8;
      } else if (lo >= 0 && hi <= 65535) {
        type = LabelType::kUint16;
      } else if (lo >= -32768 && hi <= 32767) {
        type = LabelType::kInt16;
      }
    }
  }
  absl::StatusOr<LabelVolume> out = LabelVolume::Create(g, type);
  if (!out.ok()) return out.status();
  switch (type) {
    case LabelType::kUint8:
      Convert<S, uint8_t>(raw, n, &*out);
      break;
    case LabelType::kUint16:
      Convert<S, uint16_t>(raw, n, &*out);
      break;
    case LabelType::kInt16:
      Convert<S, int16_t>(raw, n, &*out);
      break;
    case LabelType::kInt32:
      Convert<S, int32_t>(raw, n, &*out);
      break;
  }
  return out;
}

// MetaIO names a .mhd's data file after the header it writes, here the temporary one: the data
// goes to PATH's stem + ".raw" beside it, and the header (still temporary, renamed after this)
// is made to name that.
absl::Status PlaceDetachedData(const std::string& path, const std::string& temp_path) {
  namespace fs = std::filesystem;
  const fs::path temp_data = fs::path(temp_path).replace_extension(".raw");
  const fs::path data = fs::path(path).replace_extension(".raw");
  std::ifstream in(temp_path, std::ios::binary);
  std::string header((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  const std::string key = "ElementDataFile = ";
  const size_t at = header.rfind(key);
  std::error_code ec;
  if (at == std::string::npos || !fs::exists(temp_data, ec)) {
    fs::remove(temp_data, ec);
    return absl::InternalError(absl::StrFormat("cannot write '%s': MetaIO wrote no data file", path));
  }
  header = header.substr(0, at) + key + data.filename().string() + "\n";
  std::ofstream out(temp_path, std::ios::binary | std::ios::trunc);
  out << header;
  out.close();
  fs::rename(temp_data, data, ec);
  if (!out || ec) {
    fs::remove(temp_data, ec);
    return absl::UnavailableError(absl::StrFormat("cannot write '%s'", data.string()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<LabelVolume> ReadLabelVolume(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return absl::NotFoundError(absl::StrFormat("cannot read '%s': no such file", path));
  }
  if (std::filesystem::is_directory(path, ec)) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot read '%s': it is a directory", path));
  }
  if (!HasImageExtension(path)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot read '%s': unsupported format (expected .nii, .nii.gz, .nrrd, .nhdr, .mha or .mhd)",
        path));
  }
  if (absl::Status s = CheckRawSpacing(path); !s.ok()) return s;
  // A truncated or corrupted file is refused before ITK reads it as if whole.
  if (absl::Status s = CheckImageDataComplete(path); !s.ok()) return s;
  RegisterImageFormats();
  StderrCapture capture;
  try {
    itk::ImageIOBase::Pointer io =
        itk::ImageIOFactory::CreateImageIO(path.c_str(), itk::IOFileModeEnum::ReadMode);
    if (io.IsNull()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "cannot read '%s': not a readable NIfTI, NRRD or MetaImage file", path));
    }
    io->SetFileName(path);
    io->ReadImageInformation();
    const unsigned dims = io->GetNumberOfDimensions();
    if (io->GetNumberOfComponents() != 1) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "'%s' has %d components per voxel: a label image has one", path,
          io->GetNumberOfComponents()));
    }
    VolumeGeometry g;
    for (unsigned a = 3; a < dims; ++a) {
      if (io->GetDimensions(a) != 1) {
        return absl::InvalidArgumentError(
            absl::StrFormat("'%s' is a %d-D image: a label volume is 3-D", path, dims));
      }
    }
    if (dims < 3) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "'%s' is a %d-D image: a label volume is 3-D (at least 2 voxels along each axis)", path,
          dims));
    }
    for (int a = 0; a < 3; ++a) {
      g.dims[a] = static_cast<int64_t>(io->GetDimensions(a));
      g.spacing[a] = io->GetSpacing(a);
      g.origin[a] = io->GetOrigin(a);
      const std::vector<double> column = io->GetDirection(a);
      for (int r = 0; r < 3; ++r) g.direction[r * 3 + a] = r < static_cast<int>(column.size()) ? column[r] : 0.0;
    }
    if (absl::Status s = ValidateGeometry(g); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrFormat("'%s': %s", path, s.message()));
    }
    itk::ImageIORegion region(dims);
    for (unsigned a = 0; a < dims; ++a) {
      region.SetIndex(a, 0);
      region.SetSize(a, io->GetDimensions(a));
    }
    io->SetIORegion(region);
    const size_t bytes = io->GetImageSizeInBytes();
    std::vector<char> raw(bytes);
    io->Read(raw.data());
    switch (io->GetComponentType()) {
      case Component::UCHAR:
        return ToLabels<uint8_t>(raw, g, path, true);
      case Component::CHAR:
        return ToLabels<int8_t>(raw, g, path, true);
      case Component::USHORT:
        return ToLabels<uint16_t>(raw, g, path, true);
      case Component::SHORT:
        return ToLabels<int16_t>(raw, g, path, true);
      case Component::UINT:
        return ToLabels<uint32_t>(raw, g, path, true);
      case Component::INT:
        return ToLabels<int32_t>(raw, g, path, true);
      case Component::ULONG:
      case Component::ULONGLONG:
        return ToLabels<uint64_t>(raw, g, path, true);
      case Component::LONG:
      case Component::LONGLONG:
        return ToLabels<int64_t>(raw, g, path, true);
      case Component::FLOAT:
        return ToLabels<float>(raw, g, path, false);
      case Component::DOUBLE:
        return ToLabels<double>(raw, g, path, false);
      default:
        return absl::InvalidArgumentError(
            absl::StrFormat("'%s' has an unsupported voxel type", path));
    }
  } catch (const itk::ExceptionObject& e) {
    // The libraries' own words say more than ITK's wrapper ("No such file" for a parse error).
    const std::string printed = capture.Restore();
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot read '%s': %s", path, printed.empty() ? ItkMessage(e) : printed));
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("cannot read '%s': not enough memory", path));
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot read '%s': %s", path, e.what()));
  }
}

absl::Status WriteLabelVolume(const std::string& path, const LabelVolume& volume) {
  if (!HasImageExtension(path)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot write '%s': unsupported format (expected .nii, .nii.gz, .nrrd, .nhdr, .mha or .mhd)",
        path));
  }
  RegisterImageFormats();
  return WriteFileAtomically(path, [&](const std::string& temp_path) -> absl::Status {
    try {
      itk::ImageIOBase::Pointer io =
          itk::ImageIOFactory::CreateImageIO(temp_path.c_str(), itk::IOFileModeEnum::WriteMode);
      if (io.IsNull()) return absl::InternalError("no image writer for " + path);
      const VolumeGeometry& g = volume.geometry();
      io->SetNumberOfDimensions(3);
      for (int a = 0; a < 3; ++a) {
        io->SetDimensions(a, static_cast<itk::SizeValueType>(g.dims[a]));
        io->SetSpacing(a, g.spacing[a]);
        io->SetOrigin(a, g.origin[a]);
        io->SetDirection(a, std::vector<double>{g.direction[a], g.direction[3 + a], g.direction[6 + a]});
      }
      io->SetPixelType(itk::IOPixelEnum::SCALAR);
      io->SetNumberOfComponents(1);
      switch (volume.type()) {
        case LabelType::kUint8:
          io->SetComponentType(Component::UCHAR);
          break;
        case LabelType::kUint16:
          io->SetComponentType(Component::USHORT);
          break;
        case LabelType::kInt16:
          io->SetComponentType(Component::SHORT);
          break;
        case LabelType::kInt32:
          io->SetComponentType(Component::INT);
          break;
      }
      io->SetUseCompression(absl::EndsWithIgnoreCase(path, ".gz") || absl::EndsWithIgnoreCase(path, ".nrrd") ||
                            absl::EndsWithIgnoreCase(path, ".mha"));
      io->SetFileName(temp_path);
      itk::ImageIORegion region(3);
      for (int a = 0; a < 3; ++a) {
        region.SetIndex(a, 0);
        region.SetSize(a, static_cast<itk::SizeValueType>(g.dims[a]));
      }
      io->SetIORegion(region);
      io->WriteImageInformation();
      io->Write(volume.bytes().data());
      if (absl::EndsWithIgnoreCase(path, ".mhd")) return PlaceDetachedData(path, temp_path);
      return absl::OkStatus();
    } catch (const itk::ExceptionObject& e) {
      return absl::UnavailableError(absl::StrFormat("cannot write '%s': %s", path, ItkMessage(e)));
    }
  });
}

}  // namespace mmt
