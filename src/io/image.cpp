#include "io/image.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "util/error.hpp"

namespace wmscene::io {

namespace fs = std::filesystem;

bool is_image_file(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".bmp" || ext == ".ppm" ||
         ext == ".pgm" || ext == ".tif" || ext == ".tiff";
}

cv::Size image_header_size(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char h[32] = {0};
  in.read(reinterpret_cast<char*>(h), sizeof h);
  const auto got = in.gcount();
  if (got >= 24 && h[0] == 0x89 && h[1] == 'P' && h[2] == 'N' && h[3] == 'G') {
    const int w = (h[16] << 24) | (h[17] << 16) | (h[18] << 8) | h[19];
    const int ht = (h[20] << 24) | (h[21] << 16) | (h[22] << 8) | h[23];
    return {w, ht};
  }
  if (got >= 26 && h[0] == 'B' && h[1] == 'M') {
    const int w = h[18] | (h[19] << 8) | (h[20] << 16) | (h[21] << 24);
    const int ht = h[22] | (h[23] << 8) | (h[24] << 16) | (h[25] << 24);
    return {std::abs(w), std::abs(ht)};
  }
  if (got >= 4 && h[0] == 0xFF && h[1] == 0xD8) {  // JPEG: walk the markers to SOFn
    in.clear();
    in.seekg(2);
    for (int guard = 0; guard < 1000 && in; ++guard) {
      int c = in.get();
      if (c != 0xFF) return {-1, -1};
      int marker = in.get();
      while (marker == 0xFF) marker = in.get();
      if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;
      const int len = (in.get() << 8) | in.get();
      if (len < 2) return {-1, -1};
      if ((marker >= 0xC0 && marker <= 0xCF) && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
        in.get();
        const int ht = (in.get() << 8) | in.get();
        const int w = (in.get() << 8) | in.get();
        return {w, ht};
      }
      in.seekg(len - 2, std::ios::cur);
    }
  }
  if (got >= 3 && h[0] == 'P' && h[1] >= '1' && h[1] <= '6') {  // PBM/PGM/PPM: "Pn W H", # comments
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
      v[k] = std::min<long long>(x, 1 << 30);
    }
    return {static_cast<int>(v[0]), static_cast<int>(v[1])};
  }
  return {-1, -1};
}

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

cv::Mat load_image(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw util::InputError(path + ": image file is missing");
  if (fs::is_directory(path, ec)) throw util::InputError(path + ": is a folder, not an image");
  const auto bytes = fs::file_size(path, ec);
  if (ec) throw util::InputError(path + ": cannot read the image file");
  if (bytes == 0) throw util::InputError(path + ": image file is empty (0 bytes)");
  const cv::Size hs = image_header_size(path);
  if (hs.width > 0 && static_cast<long long>(hs.width) * hs.height > kMaxImagePixels)
    throw util::InputError(path + ": image of " + std::to_string(hs.width) + "x" + std::to_string(hs.height) +
                           " is larger than the limit of " + std::to_string(kMaxImagePixels) + " pixels");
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
