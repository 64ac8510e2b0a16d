#include "eval/conditions.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/masks.hpp"
#include "features/extract.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"

namespace wmscene::eval {

namespace {

const char* const kAccepted =
    "none, dark, dark3, bright, blur, noise, warm, gain=G, gamma=E, blur=S or noise=S";

double parse_value(const std::string& text, const std::string& number, double hi) {
  double v = 0;
  size_t used = 0;
  try {
    v = std::stod(number, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != number.size() || !std::isfinite(v) || v <= 0 || v > hi) {
    std::ostringstream why;
    why << "the value must be a number in (0, " << hi << "], got \"" << number << "\"";
    throw util::InputError("condition \"" + text + "\": " + why.str());
  }
  return v;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw util::InputError(path + ": cannot be read");
  return bytes;
}

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

}  // namespace

Condition Condition::parse(const std::string& text) {
  Condition c;
  c.name = text;
  const auto eq = text.find('=');
  const std::string key = text.substr(0, eq);
  if (eq == std::string::npos) {
    if (text == "none") return c;
    if (text == "dark") return {Kind::Gain, 0.5, text};
    if (text == "dark3") return {Kind::Gain, 0.3, text};
    if (text == "bright") return {Kind::Gamma, 0.6, text};
    if (text == "blur") return {Kind::Blur, 1.5, text};
    if (text == "noise") return {Kind::Noise, 10.0, text};
    if (text == "warm") return {Kind::Warm, 0.0, text};
  } else {
    const std::string number = text.substr(eq + 1);
    if (key == "gain") return {Kind::Gain, parse_value(text, number, 4.0), text};
    if (key == "gamma") return {Kind::Gamma, parse_value(text, number, 4.0), text};
    if (key == "blur") return {Kind::Blur, parse_value(text, number, 20.0), text};
    if (key == "noise") return {Kind::Noise, parse_value(text, number, 100.0), text};
  }
  throw util::InputError("condition \"" + text + "\": unknown; expected " + kAccepted);
}

std::vector<std::string> standard_conditions() { return {"dark", "dark3", "bright", "blur", "noise", "warm"}; }

cv::Mat apply_condition(const cv::Mat& bgr8, const Condition& c, uint64_t seed) {
  util::require(bgr8.type() == CV_8UC3 && !bgr8.empty(), "apply_condition",
                "needs a non-empty 8-bit frame with 3 channels (BGR)");
  cv::Mat out;
  switch (c.kind) {
    case Condition::Kind::None:
      out = bgr8.clone();
      break;
    case Condition::Kind::Gain:
      bgr8.convertTo(out, CV_8UC3, c.value);
      break;
    case Condition::Kind::Gamma: {
      cv::Mat lut(1, 256, CV_8U);
      for (int v = 0; v < 256; ++v) lut.at<uchar>(v) = cv::saturate_cast<uchar>(255.0 * std::pow(v / 255.0, c.value));
      cv::LUT(bgr8, lut, out);
      break;
    }
    case Condition::Kind::Blur:
      cv::GaussianBlur(bgr8, out, cv::Size(0, 0), c.value, c.value, cv::BORDER_REFLECT_101);
      break;
    case Condition::Kind::Noise: {
      cv::Mat noise(bgr8.size(), CV_32FC3), sum;
      cv::RNG rng(seed);
      rng.fill(noise, cv::RNG::NORMAL, 0.0, c.value);
      bgr8.convertTo(sum, CV_32FC3);
      sum += noise;
      sum.convertTo(out, CV_8UC3);  // rounds and saturates
      break;
    }
    case Condition::Kind::Warm: {
      cv::Mat ch[3];
      cv::split(bgr8, ch);
      ch[0].convertTo(ch[0], CV_8U, 0.75);
      ch[2].convertTo(ch[2], CV_8U, 1.1);
      cv::merge(ch, 3, out);
      break;
    }
  }
  return out;
}

RowSelection parse_rows(const std::string& text) {
  if (text == "all") return RowSelection::All;
  if (text == "odd") return RowSelection::Odd;
  if (text == "even") return RowSelection::Even;
  throw util::InputError("rows \"" + text + "\": expected all, odd or even");
}

ConditionSetResult write_condition_set(const std::string& labels_csv, const std::string& out_dir,
                                       const Condition& c, RowSelection rows, uint64_t seed) {
  const io::LabelTable table = io::read_labels(labels_csv);
  ConditionSetResult result;
  const std::string dir = out_dir + "/" + c.name;
  std::error_code ec;
  if (std::filesystem::weakly_canonical(dir + "/labels.csv", ec) == std::filesystem::weakly_canonical(labels_csv, ec))
    throw util::InputError(out_dir + ": the set of condition " + c.name + " would overwrite its own input " + labels_csv +
                           " (choose another --out)");
  util::make_dirs(dir);
  std::ostringstream csv;
  csv << "file";
  for (const auto& col : table.columns) csv << ',' << io::csv_field(col);
  csv << '\n';
  bool masks_made = false;
  for (size_t k = 0; k < table.paths.size(); ++k) {
    if ((rows == RowSelection::Odd && k % 2 == 1) || (rows == RowSelection::Even && k % 2 == 0)) continue;
    const std::string& src = table.paths[k];
    char prefix[32];
    std::snprintf(prefix, sizeof prefix, "%04zu-", k + 1);
    const std::string stem = prefix + std::filesystem::path(src).stem().string();
    const cv::Mat frame = io::load_image(src);  // names a missing or corrupt frame
    std::string name;
    if (c.kind == Condition::Kind::None) {  // the file itself, byte for byte
      name = stem + lower_extension(src);
      util::write_file_atomically(dir + "/" + name, read_bytes(src));
    } else {
      const cv::Mat changed = apply_condition(features::to_bgr8(frame, src), c, seed + k);
      const bool jpeg = io::format_of_extension(src) == io::ImageFormat::Jpeg;
      name = stem + (jpeg ? ".jpg" : ".png");
      std::vector<uchar> bytes;
      const std::vector<int> quality = jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, 95} : std::vector<int>{};
      if (!cv::imencode(jpeg ? ".jpg" : ".png", changed, bytes, quality))
        throw util::Error(dir + "/" + name + ": encoding failed");
      util::write_file_atomically(dir + "/" + name,
                                  std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
    }
    // A simulator frame's class mask goes along unchanged (the pixels' classes do not change
    // with the light), so evaluate --masks measures the set too.
    if (const std::string mask = mask_path(src); std::filesystem::is_regular_file(mask)) {
      if (!masks_made) util::make_dirs(dir + "/masks");
      masks_made = true;
      util::write_file_atomically(mask_path(dir + "/" + name), read_bytes(mask));
    }
    csv << io::csv_field(name);
    for (const auto& cell : table.cells[k]) csv << ',' << io::csv_field(cell);
    csv << '\n';
    ++result.frames;
  }
  if (result.frames == 0) throw util::InputError(labels_csv + ": no row selected (" + std::to_string(table.paths.size()) + " rows)");
  result.labels_csv = dir + "/labels.csv";
  util::write_file_atomically(result.labels_csv, csv.str());
  return result;
}

}  // namespace wmscene::eval
