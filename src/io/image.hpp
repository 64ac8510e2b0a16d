// Reading images from files, with the checks a robot needs on frames it does not control.
#pragma once
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace wmscene::io {

// Largest image accepted (pixels); larger ones are refused before they are decoded.
constexpr long long kMaxImagePixels = 40LL * 1000 * 1000;

// Reads an image as stored (8/16-bit, grey/colour/alpha); InputError naming the file when it is
// missing, empty, not a decodable image, or larger than kMaxImagePixels.
cv::Mat load_image(const std::string& path);

// Width and height from the file header (PNG, JPEG, BMP, PPM/PGM); {-1, -1} when unknown.
cv::Size image_header_size(const std::string& path);

// File extensions treated as images in folders.
bool is_image_file(const std::string& path);

// The images of a folder, sorted by name (InputError when the folder is missing).
std::vector<std::string> list_images(const std::string& dir);

}  // namespace wmscene::io
