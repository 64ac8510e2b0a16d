#include "pipeline/feature_cache.hpp"

#include <filesystem>

#include "features/features_file.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"

namespace wmscene::pipeline {

namespace fs = std::filesystem;

FeatureCache::FeatureCache(std::string dir, const features::FeatureParams& params)
    : dir_(std::move(dir)), params_(params), params_hash_(util::text_fingerprint(params.describe())) {
  std::error_code ec;
  if (fs::exists(dir_, ec) && !fs::is_directory(dir_, ec))
    throw util::InputError("--features-cache: '" + dir_ + "' is not a folder");
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_))
    throw util::InputError("--features-cache: cannot create the folder '" + dir_ + "'" + (ec ? ": " + ec.message() : ""));
}

std::string FeatureCache::path_for(const std::string& fingerprint) const {
  return (fs::path(dir_) / (fingerprint + "-" + params_hash_ + ".h5")).string();
}

std::optional<features::FrameFeatures> FeatureCache::load(const std::string& fingerprint, const std::string& what) const {
  if (fingerprint.empty()) return std::nullopt;
  const std::string path = path_for(fingerprint);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  try {
    features::FrameFeatures f = features::read_features_file(path);
    if (f.params != params_) {
      util::log().warn("features cache: {} holds features of other parameters ({}); extracting {} again", path,
                       f.params.describe(), what);
      return std::nullopt;
    }
    return f;
  } catch (const util::InputError& e) {
    util::log().warn("features cache: {} cannot be used ({}); extracting {} again", path, e.what(), what);
    return std::nullopt;
  }
}

void FeatureCache::store(const std::string& fingerprint, const features::FrameFeatures& f, const std::string& source) {
  if (!writable_ || fingerprint.empty()) return;
  try {
    features::write_features_file(path_for(fingerprint), f, source);
  } catch (const util::Interrupted&) {
    throw;
  } catch (const util::Error& e) {
    util::log().warn("features cache: cannot write to {} ({}); going on without caching", dir_, e.what());
    writable_ = false;
  }
}

}  // namespace wmscene::pipeline
