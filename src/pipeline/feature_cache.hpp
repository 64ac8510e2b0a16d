// A folder of per-frame features files (`--features-cache DIR`): build-model and evaluate read
// a frame's features from it instead of extracting them again, and write each frame they
// extract, so an interrupted build resumes from the last whole frame and repeated experiments
// on the same frames skip the feature stage.
//
// A frame's entry is DIR/<content fingerprint>-<parameters hash>.h5, a features file
// (features/features_file.hpp) written atomically; it is used only when its parameters equal
// the build's and its grid fits the image. An entry that cannot be read (corrupt, truncated,
// hostile: the reader runs in a child process) or that does not match is reported, extracted
// again and rewritten. A failed write (a full disk, a read-only folder) is reported once and the
// run goes on without caching: the cache never costs a result.
#pragma once
#include <optional>
#include <string>

#include "features/feature_set.hpp"
#include "features/params.hpp"

namespace wmscene::pipeline {

class FeatureCache {
 public:
  // dir is created if missing; InputError naming --features-cache when it is not a folder or
  // cannot be created.
  FeatureCache(std::string dir, const features::FeatureParams& params);

  // The entry's path for a frame whose content fingerprint is fingerprint (util::file_fingerprint).
  std::string path_for(const std::string& fingerprint) const;
  // The cached features of that frame, or nothing (no entry, or one that is unreadable or of
  // other parameters: a warning names it). Reads in a child process: call it before the
  // process starts threads (docs/reliability.md, util/isolate.hpp).
  std::optional<features::FrameFeatures> load(const std::string& fingerprint, const std::string& what) const;
  // Writes the frame's entry; on failure warns (once) and stops writing.
  void store(const std::string& fingerprint, const features::FrameFeatures& f, const std::string& source);

  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  features::FeatureParams params_;
  std::string params_hash_;
  bool writable_ = true;
};

}  // namespace wmscene::pipeline
