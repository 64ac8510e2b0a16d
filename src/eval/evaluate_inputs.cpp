// The frames of an evaluation, read from its label CSVs and image lists and checked before the
// long work, and the splits of its protocol (two passes, or leave-one-out / K folds).
#include <algorithm>
#include <filesystem>
#include <set>

#include "eval/evaluate_internal.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

namespace wmscene::eval::detail {

namespace fs = std::filesystem;
using util::InputError;

std::string path_key(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(path, ec);
  return ec ? fs::path(path).lexically_normal().string() : p.string();
}

namespace {

// A label CSV with its margin column and the target columns checked.
struct LabelSet {
  io::LabelTable table;
  std::vector<std::vector<int>> columns;  // per target, per row
  std::vector<int> margin;                // per row
};

LabelSet read_label_set(const std::string& csv, const std::string& option, const std::vector<std::string>& targets) {
  if (!fs::exists(csv)) throw InputError(option + ": '" + csv + "' does not exist");
  LabelSet s;
  s.table = io::read_labels(csv, true);
  for (const auto& t : targets) {
    if (s.table.column_index(t) < 0) throw InputError(option + ": " + csv + " has no column '" + t + "'");
    s.columns.push_back(s.table.binary_column(t));
  }
  s.margin = s.table.column_index("margin") >= 0 ? s.table.binary_column("margin")
                                                  : std::vector<int>(s.table.paths.size(), 0);
  return s;
}

}  // namespace

Frames read_frames(const EvaluateOptions& o, bool percepts_from_all, EvaluationResult& res) {
  std::vector<std::string> files;              // the corpus, in order
  std::map<std::string, size_t> corpus_of;     // path key -> corpus index
  auto add_file = [&](const std::string& f) {
    const auto [it, added] = corpus_of.emplace(path_key(f), files.size());
    if (added) files.push_back(f);
    return it->second;
  };
  std::vector<Labelled> train_frames, test_frames;
  std::vector<size_t> percept_frames;
  const size_t T = o.targets.size();
  auto labelled_rows = [&](const LabelSet& s, std::vector<Labelled>& out, std::vector<std::string>* margin_files,
                           std::vector<std::string>* scored_files, const std::set<std::string>* allowed,
                           const std::string& images_option) {
    for (size_t r = 0; r < s.table.paths.size(); ++r) {
      if (allowed && !allowed->count(path_key(s.table.paths[r])))
        throw InputError(s.table.csv_path + ": '" + s.table.files[r] + "' is not among the images of " + images_option);
      if (s.margin[r]) {
        if (margin_files) margin_files->push_back(s.table.files[r]);
        continue;
      }
      Labelled l;
      l.corpus = add_file(s.table.paths[r]);
      for (size_t t = 0; t < T; ++t) l.label.push_back(s.columns[t][r] == 1);
      out.push_back(l);
      if (scored_files) scored_files->push_back(s.table.files[r]);
    }
  };
  if (o.leave_one_out) {
    const LabelSet ls = read_label_set(o.labels, "--labels", o.targets);
    std::set<std::string> allowed;
    if (!o.images.empty()) {
      for (const auto& f : pipeline::resolve_images(o.images)) {
        allowed.insert(path_key(f));
        percept_frames.push_back(add_file(f));
      }
    }
    labelled_rows(ls, test_frames, &res.margin_files, &res.scored_files, o.images.empty() ? nullptr : &allowed, "--images");
    if (o.images.empty())
      for (const auto& p : ls.table.paths) percept_frames.push_back(add_file(p));
    train_frames = test_frames;
    if (test_frames.size() < 3) throw InputError("--labels: " + o.labels + " holds " + std::to_string(test_frames.size()) +
                                                 " scored frames (margin 0); leave-one-out needs 3 or more");
    res.protocol = o.folds > 0 && size_t(o.folds) < test_frames.size()
                       ? std::to_string(o.folds) + "-fold cross-validation (interleaved)"
                       : "leave-one-out";
    if (percepts_from_all) res.protocol += " (percepts from all frames)";
  } else {
    const LabelSet tr = read_label_set(o.train_labels, "--train-labels", o.targets);
    const LabelSet te = read_label_set(o.test_labels, "--test-labels", o.targets);
    if (!o.train.empty())
      for (const auto& f : pipeline::resolve_images(o.train)) percept_frames.push_back(add_file(f));
    labelled_rows(tr, train_frames, nullptr, nullptr, nullptr, "");
    if (o.train.empty())
      for (const auto& l : train_frames) percept_frames.push_back(l.corpus);
    std::set<std::string> allowed;
    if (!o.test.empty())
      for (const auto& f : pipeline::resolve_images(o.test)) allowed.insert(path_key(f));
    labelled_rows(te, test_frames, &res.margin_files, &res.scored_files, o.test.empty() ? nullptr : &allowed, "--test");
    if (test_frames.empty())
      throw InputError("--test-labels: " + o.test_labels + " holds no scored frame (no row, or every row has margin 1)");
    if (allowed.size() > te.table.paths.size())
      util::log().warn("evaluate: {} images of --test have no row in {}; not scored", allowed.size() - te.table.paths.size(),
                       o.test_labels);
    res.protocol = "two-pass";
  }
  return Frames{std::move(files), std::move(corpus_of), std::move(train_frames), std::move(test_frames),
                std::move(percept_frames)};
}

std::vector<std::string> scored_masks(const EvaluateOptions& o, const Frames& frames, EvaluationResult& res) {
  if (o.masks == "off") return {};
  std::vector<std::string> masks;
  size_t missing = 0;
  std::string first_missing;
  for (const Labelled& l : frames.test) {
    masks.push_back(mask_path(frames.files[l.corpus]));
    if (fs::exists(masks.back())) continue;
    if (o.masks == "on")
      throw InputError("--masks on: " + masks.back() + " (the mask of " + frames.files[l.corpus] + ") does not exist");
    if (missing++ == 0) first_missing = masks.back();
  }
  if (missing == masks.size()) return {};  // no masks at all: nothing to say
  if (missing > 0) {
    res.notes.push_back("--masks auto: " + std::to_string(missing) + " of " + std::to_string(masks.size()) +
                        " scored frames have no mask (the first: " + first_missing +
                        "), so the percepts were not measured against the masks.");
    return {};
  }
  for (size_t k = 0; k < masks.size(); ++k) {
    const std::string& frame = frames.files[frames.test[k].corpus];
    const cv::Size size = io::image_header_size(frame);
    read_mask(masks[k], size.width > 0 ? size : io::load_image(frame).size());
  }
  return masks;
}

std::vector<Split> make_splits(const EvaluateOptions& o, const Frames& frames, bool percepts_from_all) {
  const size_t T = o.targets.size();
  std::vector<Split> splits;
  if (o.leave_one_out) {
    // Fold f holds out the scored frames i with i % K == f (K = frames: leave-one-out).
    const size_t K = o.folds > 0 ? std::min(size_t(o.folds), frames.test.size()) : frames.test.size();
    for (size_t f = 0; f < K; ++f) {
      Split s;
      std::set<size_t> held;
      for (size_t j = 0; j < frames.test.size(); ++j) {
        if (j % K == f) s.test.push_back(j), held.insert(frames.test[j].corpus);
        else s.train.push_back(j);
      }
      if (!percepts_from_all)
        for (size_t c : frames.percept_frames)
          if (!held.count(c)) s.percept_frames.push_back(c);
      splits.push_back(std::move(s));
    }
    if (percepts_from_all) splits.front().percept_frames = frames.percept_frames;
  } else {
    Split s;
    s.percept_frames = frames.percept_frames;
    for (size_t j = 0; j < frames.train.size(); ++j) s.train.push_back(j);
    for (size_t j = 0; j < frames.test.size(); ++j) s.test.push_back(j);
    splits.push_back(std::move(s));
  }
  // Every training set holds a target and another frame of every column.
  for (size_t t = 0; t < T; ++t)
    for (const auto& sp : splits) {
      size_t pos = 0;
      for (size_t j : sp.train) pos += frames.train[j].label[t];
      const size_t neg = sp.train.size() - pos;
      if (pos == 0 || neg == 0)
        throw InputError("--target " + o.targets[t] + ": " +
                         (o.leave_one_out ? "a fold's training frames hold " : "the training frames hold ") +
                         std::to_string(pos) + " targets and " + std::to_string(neg) +
                         " others (scored rows); one of each is needed");
    }
  return splits;
}

}  // namespace wmscene::eval::detail
