#include "io/image.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"

namespace wmscene::io {

namespace fs = std::filesystem;

bool is_image_file(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".bmp" || ext == ".ppm" ||
         ext == ".pgm" || ext == ".tif" || ext == ".tiff";
}

const char* format_name(ImageFormat f) {
  switch (f) {
    case ImageFormat::Png: return "PNG";
    case ImageFormat::Jpeg: return "JPEG";
    case ImageFormat::Bmp: return "BMP";
    case ImageFormat::Pnm: return "PBM/PGM/PPM";
    case ImageFormat::Tiff: return "TIFF";
    case ImageFormat::Unknown: break;
  }
  return "unknown";
}

ImageFormat format_of_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".jpg" || ext == ".jpeg") return ImageFormat::Jpeg;
  if (ext == ".png") return ImageFormat::Png;
  if (ext == ".bmp") return ImageFormat::Bmp;
  if (ext == ".pbm" || ext == ".pgm" || ext == ".ppm") return ImageFormat::Pnm;
  if (ext == ".tif" || ext == ".tiff") return ImageFormat::Tiff;
  return ImageFormat::Unknown;
}

namespace {

constexpr uint64_t kMaxSide = uint64_t(1) << 30;

int side(uint64_t v) { return static_cast<int>(std::min(v, kMaxSide)); }

// Unsigned integers of a header in its byte order.
struct Bytes {
  bool little;
  uint64_t get(const unsigned char* p, int n) const {
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= uint64_t(p[little ? i : n - 1 - i]) << (8 * i);
    return v;
  }
};

// TIFF (version 42, 12-byte IFD entries) or BigTIFF (43, 20-byte entries): ImageWidth (256)
// and ImageLength (257) of the first IFD, as SHORT, LONG or LONG8.
cv::Size tiff_size(std::ifstream& in, const unsigned char* h, std::streamsize got) {
  const Bytes b{h[0] == 'I'};
  const uint64_t version = b.get(h + 2, 2);
  const bool big = version == 43;
  if (!big && version != 42) return {-1, -1};
  if (big && (got < 16 || b.get(h + 4, 2) != 8 || b.get(h + 6, 2) != 0)) return {-1, -1};
  const uint64_t ifd = big ? b.get(h + 8, 8) : b.get(h + 4, 4);
  if (ifd > (uint64_t(1) << 40)) return {-1, -1};
  in.clear();
  in.seekg(static_cast<std::streamoff>(ifd));
  unsigned char n[8] = {0};
  const int count_bytes = big ? 8 : 2;
  in.read(reinterpret_cast<char*>(n), count_bytes);
  if (in.gcount() != count_bytes) return {-1, -1};
  const uint64_t entries = b.get(n, count_bytes);
  if (entries == 0 || entries > 4096) return {-1, -1};
  const int entry_bytes = big ? 20 : 12, value_at = big ? 12 : 8;
  long long w = -1, ht = -1;
  for (uint64_t i = 0; i < entries; ++i) {
    unsigned char e[20] = {0};
    in.read(reinterpret_cast<char*>(e), entry_bytes);
    if (in.gcount() != entry_bytes) break;
    const uint64_t tag = b.get(e, 2), type = b.get(e + 2, 2);
    if (tag != 256 && tag != 257) continue;
    uint64_t v = 0;
    if (type == 3) v = b.get(e + value_at, 2);        // SHORT
    else if (type == 4) v = b.get(e + value_at, 4);   // LONG
    else if (type == 16 && big) v = b.get(e + value_at, 8);  // LONG8
    else return {-1, -1};
    (tag == 256 ? w : ht) = side(v);
  }
  if (w < 0 || ht < 0) return {-1, -1};
  return {static_cast<int>(w), static_cast<int>(ht)};
}

// JPEG: the markers from SOI to the first SOFn. Bytes that are not a marker are skipped up to
// the next 0xFF, as libjpeg does.
cv::Size jpeg_size(std::ifstream& in) {
  in.clear();
  in.seekg(2);
  for (int guard = 0; guard < 10000 && in; ++guard) {
    int c = in.get();
    while (in && c != 0xFF) c = in.get();
    if (!in) break;
    int marker = in.get();
    while (marker == 0xFF) marker = in.get();
    if (marker < 0) break;
    if (marker == 0x00 || marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;
    if (marker == 0xD9 || marker == 0xDA) break;  // end of image or start of scan before any SOF
    const int len = (in.get() << 8) | in.get();
    if (len < 2) break;
    if ((marker >= 0xC0 && marker <= 0xCF) && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      in.get();
      const int ht = (in.get() << 8) | in.get();
      const int w = (in.get() << 8) | in.get();
      if (!in) break;
      return {w, ht};
    }
    in.seekg(len - 2, std::ios::cur);
  }
  return {-1, -1};
}

// PBM/PGM/PPM: "Pn W H" with # comments.
cv::Size pnm_size(std::ifstream& in) {
  in.clear();
  in.seekg(2);
  long long v[2] = {-1, -1};
  for (int k = 0; k < 2 && in; ++k) {
    int c = in.get();
    while (in && (std::isspace(c) || c == '#')) {
      if (c == '#') while (in && c != '\n') c = in.get();
      c = in.get();
    }
    long long x = 0;
    int digits = 0;
    while (in && std::isdigit(c) && digits < 12) x = x * 10 + (c - '0'), c = in.get(), ++digits;
    if (digits == 0) return {-1, -1};
    v[k] = side(static_cast<uint64_t>(x));
  }
  return {static_cast<int>(v[0]), static_cast<int>(v[1])};
}

}  // namespace

ImageHeader read_image_header(const std::string& path) {
  ImageHeader out;
  std::ifstream in(path, std::ios::binary);
  unsigned char h[32] = {0};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  const std::streamsize got = in.gcount();
  const Bytes be{false}, le{true};
  if (got >= 8 && std::memcmp(h, "\x89PNG\r\n\x1a\n", 8) == 0) {
    out.format = ImageFormat::Png;
    if (got >= 24 && std::memcmp(h + 12, "IHDR", 4) == 0) out.size = {side(be.get(h + 16, 4)), side(be.get(h + 20, 4))};
  } else if (got >= 3 && h[0] == 0xFF && h[1] == 0xD8 && h[2] == 0xFF) {
    out.format = ImageFormat::Jpeg;
    out.size = jpeg_size(in);
  } else if (got >= 2 && h[0] == 'B' && h[1] == 'M') {
    out.format = ImageFormat::Bmp;
    const uint64_t info = got >= 18 ? le.get(h + 14, 4) : 0;
    if (info == 12 && got >= 22) {  // BITMAPCOREHEADER: 16-bit sizes
      out.size = {side(le.get(h + 18, 2)), side(le.get(h + 20, 2))};
    } else if (info >= 16 && got >= 26) {  // BITMAPINFOHEADER and later: signed 32-bit (negative height: top-down)
      const auto w = static_cast<int32_t>(le.get(h + 18, 4)), ht = static_cast<int32_t>(le.get(h + 22, 4));
      out.size = {side(static_cast<uint64_t>(std::llabs(w))), side(static_cast<uint64_t>(std::llabs(ht)))};
    }
  } else if (got >= 3 && h[0] == 'P' && h[1] >= '1' && h[1] <= '6' && std::isspace(h[2])) {
    out.format = ImageFormat::Pnm;
    out.size = pnm_size(in);
  } else if (got >= 8 && ((h[0] == 'I' && h[1] == 'I') || (h[0] == 'M' && h[1] == 'M'))) {
    const uint64_t version = Bytes{h[0] == 'I'}.get(h + 2, 2);
    if (version == 42 || version == 43) {
      out.format = ImageFormat::Tiff;
      out.size = tiff_size(in, h, got);
    }
  }
  return out;
}

cv::Size image_header_size(const std::string& path) { return read_image_header(path).size; }

namespace {

// A JPEG must end with its EOI marker (FF D9); libjpeg decodes a truncated file with a grey
// bottom and only a warning, so the loader checks the tail itself.
bool jpeg_has_end_marker(const std::string& path, uintmax_t bytes) {
  std::ifstream in(path, std::ios::binary);
  unsigned char sig[2] = {0, 0};
  in.read(reinterpret_cast<char*>(sig), 2);
  if (in.gcount() < 2 || sig[0] != 0xFF || sig[1] != 0xD8) return true;  // not a JPEG
  const uintmax_t tail = std::min<uintmax_t>(bytes, 4096);
  std::string buf(static_cast<size_t>(tail), '\0');
  in.seekg(static_cast<std::streamoff>(bytes - tail));
  in.read(buf.data(), static_cast<std::streamsize>(tail));
  return buf.find("\xFF\xD9") != std::string::npos;
}

}  // namespace

namespace {

// Content and extension disagree: said for the first files of a run, then once that further
// ones are not reported (a whole folder of them must not flood the log).
void warn_mismatch(const std::string& path, ImageFormat content, ImageFormat extension) {
  static std::atomic<int> told{0};
  constexpr int kTell = 5;
  const int n = told.fetch_add(1);
  if (n < kTell)
    util::log().warn("{}: the content is a {} image, the extension says {}; decoded as {}", path, format_name(content),
                     format_name(extension), format_name(content));
  if (n == kTell - 1) util::log().warn("further images whose content does not match their extension are not reported");
}

}  // namespace

cv::Mat load_image(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw util::InputError(path + ": image file is missing");
  if (fs::is_directory(path, ec)) throw util::InputError(path + ": is a folder, not an image");
  if (const std::string kind = util::special_file_kind(path); !kind.empty())
    throw util::InputError(path + ": is " + kind + ", not an image file");
  const auto bytes = fs::file_size(path, ec);
  if (ec) throw util::InputError(path + ": cannot read the image file");
  if (bytes == 0) throw util::InputError(path + ": image file is empty (0 bytes)");
  const ImageHeader header = read_image_header(path);
  if (header.format == ImageFormat::Unknown)
    throw util::InputError(path + ": not a decodable image (unknown format: the content is not PNG, JPEG, BMP, "
                                  "PBM/PGM/PPM or TIFF)");
  const char* format = format_name(header.format);
  if (header.size.width < 0)
    throw util::InputError(path + ": not a decodable image (its " + std::string(format) + " header gives no image size)");
  const cv::Size hs = header.size;
  if (static_cast<long long>(hs.width) * hs.height > kMaxImagePixels)
    throw util::InputError(path + ": image of " + std::to_string(hs.width) + "x" + std::to_string(hs.height) +
                           " is larger than the limit of " + std::to_string(kMaxImagePixels) + " pixels");
  const ImageFormat named = format_of_extension(path);
  if (named != ImageFormat::Unknown && named != header.format) warn_mismatch(path, header.format, named);
  if (!jpeg_has_end_marker(path, bytes))
    throw util::InputError(path + ": truncated JPEG (no end-of-image marker)");
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw util::InputError(path + ": cannot decode image (" + e.what() + ")");
  }
  if (img.empty()) throw util::InputError(path + ": not a decodable image (corrupt, truncated or unknown format)");
  if (static_cast<long long>(img.cols) * img.rows > kMaxImagePixels)
    throw util::InputError(path + ": image larger than the limit of " + std::to_string(kMaxImagePixels) + " pixels");
  return img;
}

std::vector<std::string> list_images(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw util::InputError(dir + ": folder is missing");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && is_image_file(e.path().string())) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace wmscene::io
