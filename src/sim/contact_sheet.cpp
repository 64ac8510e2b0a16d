// Contact sheets of the frame sets write_preset writes (presets.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/presets.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"

namespace wmscene::sim {

namespace fs = std::filesystem;

void ContactSheetOptions::Check() const {
  util::require(max_frames >= 1 && max_frames <= 1000, "ContactSheetOptions.max_frames",
                "must be 1 .. 1000");
  util::require(columns >= 1 && columns <= 100, "ContactSheetOptions.columns", "must be 1 .. 100");
  util::require(thumb.width >= 16 && thumb.height >= 16 && thumb.width <= 1024 &&
                    thumb.height <= 1024,
                "ContactSheetOptions.thumb", "must be 16 .. 1024 pixels each way");
}

void write_contact_sheet(const std::string& preset_dir, const std::string& png_path,
                         const ContactSheetOptions& o) {
  o.Check();
  struct Item {
    std::string dir, file, caption;
  };
  std::vector<Item> items;
  for (const std::string sub : {"", "train", "test", "pass1", "pass2"}) {
    const std::string dir = sub.empty() ? preset_dir : preset_dir + "/" + sub;
    std::ifstream in(dir + "/labels.csv");
    if (!in) continue;
    std::string line;
    std::getline(in, line);
    std::vector<std::string> header;
    {
      std::istringstream h(line);
      for (std::string c; std::getline(h, c, ',');) header.push_back(c);
    }
    // Old layout: file,target,...; revisit: file,<place>...,margin.
    const bool has_target = header.size() > 1 && header[1] == "target";
    while (std::getline(in, line)) {
      std::istringstream row(line);
      std::vector<std::string> cells;
      for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
      if (cells.empty()) continue;
      const std::string& file = cells[0];
      std::string stem = file.substr(0, file.rfind('.'));
      std::string caption = (sub.empty() ? "" : sub + "/") + stem.substr(stem.rfind('_') + 1);
      if (has_target) {
        if (cells.size() > 1 && cells[1] == "1") caption += " T";
      } else {
        bool margin = false;
        for (size_t c = 1; c < cells.size() && c < header.size(); ++c) {
          if (cells[c] != "1") continue;
          if (header[c] == "margin") margin = true;
          else caption += " " + header[c];
        }
        if (margin) caption += " ~";
      }
      items.push_back({dir, file, caption});
    }
  }
  if (items.empty())
    throw util::InputError(preset_dir + ": no labels.csv (here or in train/, test/, pass1/, "
                           "pass2/): not a folder written by make-hallway");
  const size_t k = std::min(items.size(), size_t(o.max_frames));
  const int cols = std::min(o.columns, int(k));
  const int rows = int((k + size_t(cols) - 1) / size_t(cols));
  const int tile_h = o.thumb.height * (o.masks ? 2 : 1);
  cv::Mat sheet(rows * (tile_h + 4), cols * (o.thumb.width + 4), CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t i = 0; i < k; ++i) {
    const size_t idx = k == 1 ? 0 : (i * (items.size() - 1) + (k - 1) / 2) / (k - 1);
    const Item& it = items[idx];
    const cv::Mat img = cv::imread(it.dir + "/" + it.file, cv::IMREAD_COLOR);
    if (img.empty()) throw util::InputError(it.dir + "/" + it.file + ": cannot read image");
    const int x = int(i % size_t(cols)) * (o.thumb.width + 4) + 2;
    const int y = int(i / size_t(cols)) * (tile_h + 4) + 2;
    cv::Mat t;
    cv::resize(img, t, o.thumb, 0, 0, cv::INTER_AREA);
    // Captions that do not fit (long place names) are set smaller.
    double scale = 0.4;
    int baseline = 0;
    while (scale > 0.26 &&
           cv::getTextSize(it.caption, cv::FONT_HERSHEY_SIMPLEX, scale, 3, &baseline).width >
               o.thumb.width - 6)
      scale -= 0.04;
    cv::putText(t, it.caption, {4, o.thumb.height - 6}, cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(t, it.caption, {4, o.thumb.height - 6}, cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    t.copyTo(sheet(cv::Rect(x, y, o.thumb.width, o.thumb.height)));
    if (o.masks) {
      const std::string stem = it.file.substr(0, it.file.rfind('.'));
      const std::string mpath = it.dir + "/masks/" + stem + ".png";
      const cv::Mat mask = cv::imread(mpath, cv::IMREAD_UNCHANGED);
      if (mask.empty() || mask.type() != CV_8UC1)
        throw util::InputError(mpath + ": cannot read an 8-bit single-channel mask");
      cv::Mat m;
      cv::resize(mask, m, o.thumb, 0, 0, cv::INTER_NEAREST);
      colorize_mask(m).copyTo(sheet(cv::Rect(x, y + o.thumb.height, o.thumb.width, o.thumb.height)));
    }
  }
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", sheet, bytes, {cv::IMWRITE_PNG_COMPRESSION, 9}))
    throw util::Error(png_path + ": PNG encoding failed");
  const fs::path parent = fs::path(png_path).parent_path();
  if (!parent.empty()) util::make_dirs(parent.string());
  util::write_file_atomically(png_path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace wmscene::sim
