// Reading images from files, with the checks a robot needs on frames it does not control.
#pragma once
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace wmscene::io {

// Largest image accepted (pixels); larger ones are refused before they are decoded.
constexpr long long kMaxImagePixels = 40LL * 1000 * 1000;

// Reads an image as stored (8/16-bit, grey/colour/alpha); InputError naming the file when it is
// missing, empty, not a regular file (a FIFO is refused before it is opened, so it cannot
// block), not one of the formats below by its content, a header without a size, a header
// declaring more than kMaxImagePixels (refused before decoding), or not decodable. The format
// is decided by the content, not the extension: a file whose content does not match its
// extension (a PNG named .jpg) is decoded as what it holds, and a warning names the file and
// both formats (the first 5 such files of a run; then one line that says further ones are not
// reported).
cv::Mat load_image(const std::string& path);

// The formats the loader accepts, recognised by their signature: only these have their size
// read from the header before decoding (OpenCV would decode others, e.g. PAM or Sun raster,
// without that check).
enum class ImageFormat { Unknown, Png, Jpeg, Bmp, Pnm, Tiff };
const char* format_name(ImageFormat f);  // "PNG", "JPEG", "BMP", "PBM/PGM/PPM", "TIFF", "unknown"
// The format an extension names (.jpg/.jpeg, .png, .bmp, .pbm/.pgm/.ppm, .tif/.tiff, any case);
// Unknown for any other.
ImageFormat format_of_extension(const std::string& path);

struct ImageHeader {
  ImageFormat format = ImageFormat::Unknown;
  cv::Size size{-1, -1};  // {-1, -1} when the header gives none
};
// The format by the file's signature and the size its header declares (PNG IHDR, JPEG SOFn,
// BMP info or core header, PBM/PGM/PPM, TIFF and BigTIFF first IFD, either byte order).
// Dimensions beyond 2^30 are clamped to 2^30.
ImageHeader read_image_header(const std::string& path);
// read_image_header(path).size.
cv::Size image_header_size(const std::string& path);

// File extensions treated as images in folders.
bool is_image_file(const std::string& path);

// The images of a folder, sorted by name (InputError when the folder is missing).
std::vector<std::string> list_images(const std::string& dir);

}  // namespace wmscene::io
