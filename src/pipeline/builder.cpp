#include "pipeline/builder.hpp"
#include "pipeline/keyframes.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "features/extract.hpp"
#include "features/keypoints.hpp"
#include "percepts/hamming_mst.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "percepts/approx_mst.hpp"
#include "percepts/mst.hpp"
#include "percepts/table.hpp"
#include "pipeline/feature_cache.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/plot.hpp"
#include "util/progress.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::pipeline {

namespace fs = std::filesystem;
using util::InputError;

void ClassifierOptions::Check() const {
  if (!enabled()) return;
  util::require(!target_column.empty(), "--target", "is required with --labels");
  util::require(wm_size >= 1 && wm_size <= 6, "--wm-size", "must be in 1..6");
  util::require(epsilon >= 0 && epsilon <= 1, "--epsilon", "must be a probability in [0, 1]");
  util::require(alpha > 0 && alpha <= 10, "--alpha", "must be in (0, 10]");
  util::require(train_trials == 0 || (train_trials >= 2 && train_trials <= 1000000), "--train-trials",
                "must be 0 (auto) or in 2..1000000");
  wm::mode_from_string(wm_mode, "--wm-mode");
  baselines::check_input(baseline_input, "--baseline-input");
  util::require(baseline_threshold == "fitted" || baseline_threshold == "cv", "--baseline-threshold",
                "must be fitted or cv, not '" + baseline_threshold + "'");
  util::require(wm_threshold == "fitted" || wm_threshold == "cv", "--wm-threshold",
                "must be fitted or cv, not '" + wm_threshold + "'");
  util::require(std::isfinite(svm_c) && svm_c > 0 && svm_c <= 1e6, "--svm-c", "must be in (0, 1e6]");
  util::require(wm_solver == "lstd" || wm_solver == "online", "--wm-solver",
                "must be lstd or online, not '" + wm_solver + "'");
  util::require(std::isfinite(wm_ridge) && wm_ridge > 0 && wm_ridge <= 1e6, "--wm-ridge", "must be in (0, 1e6]");
  util::require(wm_mean == "frame" || wm_mean == "chunks", "--wm-mean", "must be frame or chunks, not '" + wm_mean + "'");
  util::require(wm_area_levels >= 1 && wm_area_levels <= 8, "--wm-area-levels", "must be in 1..8");
  wm::or_code_from_string(wm_or_code, "--wm-or-code");
  wm::vote_rule_from_string(vote_rule(), "--wm-vote-rule");
  util::require(!wm_test_prior || std::isnan(*wm_test_prior) || (std::isfinite(*wm_test_prior) && wm_mode == "reliable"),
                "--wm-test-prior", "must be finite (or off) and a value needs --wm-mode reliable");
}

bool ClassifierOptions::full_information() const {
  return wm_full_information ? *wm_full_information : wm_mode == "reliable";
}

double ClassifierOptions::test_prior() const {
  if (wm_test_prior) return *wm_test_prior;
  return wm_mode == "reliable" ? kReliableTestPrior : std::numeric_limits<double>::quiet_NaN();
}

void BuildOptions::CheckMst() const {
  util::require(core_k >= 0 && core_k <= 1000, "--core-k", "must be in 0..1000");
  percepts::check_mst_method(mst, "--mst");
  util::require(mst_k >= 1 && mst_k <= 1000, "--mst-k", "must be in 1..1000");
  util::require(mst != "approx" || core_k == 0, "--mst",
                "approx needs the plain distance (--core-k 0): mutual reachability needs exact core distances");
}

void BuildOptions::Check() const {
  util::require(!images.empty(), "--images", "is required");
  util::require(!out.empty(), "--out", "is required");
  features::DeviceSpec::parse(device);
  util::require(threads >= 1 && threads <= 256, "--threads", "must be in 1..256");
  CheckMst();
  params.Check();
  cluster.Check();
  tree.Check();
  classifiers.Check();
  perceive.Check();
  util::require(max_df > 0.0 && max_df <= 1.0, "--max-df", "must be a share in (0, 1]");
  util::require(min_persistence >= 0.0 && min_persistence <= 1.0, "--min-persistence", "must be a share in [0, 1]");
  util::require(std::isfinite(match_ratio) && match_ratio <= 1.0, "--match-ratio", "must be 0 (off) or in (0, 1]");
  util::require(percept_rows == "all" || percept_rows == "distinct", "--percept-rows",
                "must be all or distinct, not '" + percept_rows + "'");
  distinct.Check();
  landmarks.Check();
  KeyframeSpec::parse(keyframes);  // InputError naming --keyframes
  CheckUnits();
}

void apply_unit_defaults(BuildOptions& o, bool min_size_given, bool max_chunks_given) {
  if (!o.params.keypoint_units()) return;
  if (!min_size_given) o.cluster.min_cluster_rows = kKeypointMinClusterRows;
  if (!max_chunks_given) o.perceive.max_chunks = 0;
  o.perceive.blobs.merge_percepts = true;  // keypoint chunks are one per percept
  apply_unit_vote_rule(o.classifiers, o.params);
}

void apply_unit_vote_rule(ClassifierOptions& c, const features::FeatureParams& params) {
  if (params.keypoint_units() && !c.wm_vote_rule) c.wm_vote_rule = kKeypointVoteRule;
}

void BuildOptions::CheckUnits() const {
  if (params.keypoint_units()) {  // docs/percepts.md "Keypoint percepts"
    util::require(features_cache.empty(), "--features-cache", "keeps window features; --units orb extracts its keypoints anew");
    util::require(mst != "approx", "--mst", "approx is for windows; --units orb always takes the exact tree of its descriptors");
    util::require(core_k == 0, "--core-k", "--units orb takes the plain distance");
    util::require(percept_rows == "all", "--percept-rows", "distinct is for windows");
    util::require(cluster.rule == "condensed", "--cut", "--units orb needs the condensed cut");
    util::require(cluster.join != "gate" && cluster.select == "leaf" && cluster.epsilon == 0.0, "--join",
                  "--units orb: descriptors outside the cores stay unassigned (--join-factor sets how far a core "
                  "reaches); gate, eom and --epsilon-merge are for windows");
  } else {
    util::require(match_ratio <= 0.0, "--match-ratio", "is the ratio test of keypoint matches (--units orb)");
    util::require(!landmarks.enabled(), "--landmark-share", "groups keypoint percepts (--units orb)");
  }
}

double BuildOptions::match_ratio_used() const {
  if (!params.keypoint_units()) return 0.0;
  return match_ratio < 0.0 ? kDefaultMatchRatio : match_ratio;
}

std::vector<std::string> resolve_images(const std::string& spec) {
  std::error_code ec;
  if (fs::is_directory(spec, ec)) {
    auto files = io::list_images(spec);
    if (files.empty()) throw InputError("--images: folder '" + spec + "' holds no images");
    return files;
  }
  if (!fs::exists(spec, ec)) throw InputError("--images: '" + spec + "' does not exist");
  if (fs::path(spec).extension() != ".csv")
    throw InputError("--images: '" + spec + "' is neither a folder nor a manifest .csv");
  auto t = io::read_labels(spec, true);
  if (t.paths.empty()) throw InputError("--images: manifest '" + spec + "' lists no files");
  return t.paths;
}

std::string BuildReport::summary() const {
  std::ostringstream s;
  s << "images " << images << ", vectors " << vectors << ", unassigned " << unassigned << " ("
    << (vectors ? 100.0 * unassigned / vectors : 0.0) << "%), search tree " << tree_nodes << " nodes, depth "
    << tree_depth << "\n";
  s << "stage                 seconds   peak RSS MiB\n";
  for (const auto& st : stages) {
    char line[128];
    std::snprintf(line, sizeof line, "%-20s %8.2f %12.0f\n", st.name.c_str(), st.seconds, st.peak_rss_mib);
    s << line;
  }
  return s.str();
}

namespace {

// Mean BGR of each window (integral images).
std::vector<std::array<float, 3>> window_means(const cv::Mat& bgr, const features::WindowGrid& g) {
  cv::Mat integral;
  cv::integral(bgr, integral, CV_64F);
  std::vector<std::array<float, 3>> out(static_cast<size_t>(g.count()));
  const double area = double(g.window) * g.window;
  for (int w = 0; w < g.count(); ++w) {
    const int x0 = g.x(w), y0 = g.y(w), x1 = x0 + g.window, y1 = y0 + g.window;
    const cv::Vec3d s = integral.at<cv::Vec3d>(y1, x1) - integral.at<cv::Vec3d>(y0, x1) -
                        integral.at<cv::Vec3d>(y1, x0) + integral.at<cv::Vec3d>(y0, x0);
    for (int c = 0; c < 3; ++c) out[static_cast<size_t>(w)][static_cast<size_t>(c)] = static_cast<float>(s[c] / area);
  }
  return out;
}

void check_stop() {
  if (util::stop_requested()) throw util::Error("interrupted; no model was written");
}

}  // namespace

cv::Mat segmentation_image(const model::Model& m, const cv::Mat& bgr, const features::WindowGrid& grid,
                           const std::vector<int32_t>& labels) {
  cv::Mat seg(bgr.size(), CV_8UC3, plot::label_colour(0));
  // Paint windows in grid order at their shift-sized cells (the window's top-left M x M area
  // plus the remainder at the right/bottom edge), so the segmentation tiles the frame.
  for (int w = 0; w < grid.count(); ++w) {
    const int col = w % grid.cols, row = w / grid.cols;
    const int x0 = grid.x(w), y0 = grid.y(w);
    const int x1 = col == grid.cols - 1 ? bgr.cols : x0 + grid.shift;
    const int y1 = row == grid.rows - 1 ? bgr.rows : y0 + grid.shift;
    const int l = labels[static_cast<size_t>(w)];
    m.percept_name(l);  // range check
    const cv::Scalar colour = plot::label_colour(l);
    cv::rectangle(seg, cv::Rect(x0, y0, std::min(x1, bgr.cols) - x0, std::min(y1, bgr.rows) - y0), colour, cv::FILLED);
  }
  cv::Mat out;
  cv::hconcat(bgr, seg, out);
  return out;
}

void draw_keypoint_labels(cv::Mat& img, const model::Model& m, const std::vector<float>& points,
                          const std::vector<int32_t>& labels) {
  util::require(points.size() == 2 * labels.size(), "draw_keypoint_labels", "needs one x, y pair per label");
  for (int pass = 0; pass < 2; ++pass)  // unassigned first, so the percepts' discs stay on top
    for (size_t i = 0; i < labels.size(); ++i) {
      const int l = labels[i];
      m.percept_name(l);  // range check
      if ((l > 0) != (pass == 1)) continue;
      const cv::Point at(static_cast<int>(std::lround(points[2 * i])), static_cast<int>(std::lround(points[2 * i + 1])));
      if (l == 0) {
        cv::circle(img, at, 2, plot::label_colour(0), cv::FILLED);
      } else {
        cv::circle(img, at, 5, plot::label_colour(l), cv::FILLED);
        cv::circle(img, at, 5, cv::Scalar(0, 0, 0), 1);
      }
    }
}

cv::Mat keypoint_image(const model::Model& m, const cv::Mat& bgr, const std::vector<float>& points,
                       const std::vector<int32_t>& labels) {
  cv::Mat dim = bgr * 0.5;
  draw_keypoint_labels(dim, m, points, labels);
  cv::Mat out;
  cv::hconcat(bgr, dim, out);
  return out;
}

FeatureCorpus extract_corpus(const std::vector<std::string>& files, const features::FeatureParams& params,
                             const std::string& device, io::OnBadImage on_bad_image, bool keep_images,
                             const std::string& cache_dir, std::vector<std::string> prints) {
  FeatureCorpus c;
  if (prints.empty()) {
    prints.resize(files.size());
    for (size_t i = 0; i < files.size(); ++i) prints[i] = util::file_fingerprint(files[i]);
  }
  util::require(prints.size() == files.size(), "extract_corpus", "needs one fingerprint per file");
  // Cached frames first: the reads fork (util/isolate.hpp), so they run before the extractor
  // (OpenCL starts threads) exists.
  std::optional<FeatureCache> cache;
  std::vector<std::optional<features::FrameFeatures>> cached(files.size());
  std::vector<double> cached_ms(files.size(), 0.0);
  if (!cache_dir.empty()) {
    cache.emplace(cache_dir, params);
    for (size_t i = 0; i < files.size(); ++i) {
      check_stop();
      util::Stopwatch clock;
      cached[i] = cache->load(prints[i], files[i]);
      cached_ms[i] = clock.ms();
    }
  }
  std::optional<features::Extractor> ex;  // made for the first frame the cache does not hold
  util::Progress progress("features", files.size());
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string& file = files[i];
    check_stop();
    cv::Mat bgr;
    features::WindowGrid grid;
    try {
      bgr = features::to_bgr8(io::load_image(file), file);
      grid = features::WindowGrid::of(bgr.cols, bgr.rows, params);
    } catch (const InputError& e) {
      if (on_bad_image == io::OnBadImage::Fail) throw;
      util::log().warn("skipping {}", e.what());
      continue;
    }
    if (cached[i] && cached[i]->grid.cols == grid.cols && cached[i]->grid.rows == grid.rows) {
      c.frames.push_back(std::move(*cached[i]));
      c.extract_ms.push_back(cached_ms[i]);
      ++c.cached;
    } else {
      if (cached[i]) util::log().warn("features cache: {} was cached for another frame size; extracting it again", file);
      if (!ex) {
        ex.emplace(params, features::DeviceSpec::parse(device));
        util::log().info("features of {} images on {} ({})", files.size(), ex->device_name(), params.describe());
        c.device = ex->device_name();
      }
      util::Stopwatch clock;
      c.frames.push_back(ex->extract(bgr, file));
      c.extract_ms.push_back(clock.ms());
      if (cache) cache->store(prints[i], c.frames.back(), file);
    }
    c.means.push_back(params.keypoint_units() ? features::point_means(bgr, c.frames.back().points, params.window)
                                              : window_means(bgr, c.frames.back().grid));
    c.files.push_back(file);
    c.hashes.push_back(prints[i]);
    if (keep_images) c.images.push_back(bgr);
    progress.step();
  }
  progress.done();
  if (cache) {
    util::log().info("features: {} of {} frames from the cache {}", c.cached, c.frames.size(), cache->dir());
    if (!ex) c.device = "cache";
  }
  return c;
}

namespace {

std::shared_ptr<features::FeatureSet> stack_features(const FeatureCorpus& corpus, const std::vector<size_t>& use,
                                                     const BuildOptions& o) {
  auto db = std::make_shared<features::FeatureSet>();
  db->hist_bins = o.params.hist_bins();
  db->texture_dims = o.params.texture_dims();
  db->window_pixels = o.params.window_pixels();
  for (size_t i : use) {
    if (i >= corpus.frames.size()) throw util::Error("learn_percepts: frame index out of range");
    if (!(corpus.frames[i].params == o.params))
      throw InputError(corpus.files[i] + ": features of other parameters than the build's");
    db->append(corpus.frames[i].set);
  }
  if (db->rows() < 2) throw InputError("--images: fewer than two windows of readable training images");
  return db;
}

percepts::MstOptions mst_options(const BuildOptions& o, const features::FeatureSet& db) {
  percepts::MstOptions mo;
  mo.threads = o.threads;
  mo.core_k = o.core_k;
  if (db.texture_dims > 0) mo.texture_groups = std::min(mo.texture_groups, db.texture_dims);
  return mo;
}

}  // namespace

bool pools_segments(const features::FeatureParams& p) { return p.segments != "none" && p.segment.pool == "segment"; }

bool uses_approx_mst(const BuildOptions& o, size_t vectors) {
  return !o.params.keypoint_units() && percepts::approx_chosen(o.mst, vectors);
}

CorpusMst corpus_mst(const FeatureCorpus& corpus, const std::vector<size_t>& use, const BuildOptions& o) {
  util::require(o.core_k == 0, "--core-k", "a shared MST for folds needs the plain distance (core k 0)");
  const auto db = stack_features(corpus, use, o);
  util::require(!uses_approx_mst(o, db->rows()), "corpus_mst", "a shared MST for folds is the exact tree");
  return {use, percepts::minimum_spanning_tree(*db, mst_options(o, *db))};
}

namespace {

// --landmark-share: the cut's keypoint percepts joined into landmark groups by where and when
// they are seen together (percepts/cooccur.hpp). A group is one percept from here on; its reach
// is the narrowest of its cores' (the widest lets frames of another building in: 7-14 false
// alarms of the WM against 3-5, docs/results/percepts.md twenty-sixth round).
void group_landmarks(const FeatureCorpus& corpus, const std::vector<size_t>& use, const std::vector<int32_t>& frame_of,
                     const percepts::GroupOptions& options, percepts::Clustering& cl) {
  std::vector<float> xy;
  std::vector<double> diagonal;
  for (size_t i : use) {
    const features::FrameFeatures& f = corpus.frames[i];
    xy.insert(xy.end(), f.points.begin(), f.points.end());
    diagonal.push_back(std::hypot(double(f.grid.cols), double(f.grid.rows)));
  }
  const std::vector<int> group = percepts::cooccurrence_groups(cl.labels, frame_of, xy, diagonal, cl.clusters, options);
  const int before = cl.clusters;
  percepts::apply_groups(cl, group);
  util::log().info("landmarks: {} percepts joined into {} groups (share {:.3g}, radius {:.3g})", before, cl.clusters,
                   options.min_share, options.radius);
}

}  // namespace

model::Model learn_percepts(const FeatureCorpus& corpus, const std::vector<size_t>& use, const BuildOptions& o,
                            BuildReport* report, const CorpusMst* base) {
  BuildReport rep;
  util::Stopwatch stage;
  auto end_stage = [&](const std::string& name) {
    rep.stages.push_back({name, stage.seconds(), util::peak_rss_mib()});
    util::log().info("{}: {:.2f} s", name, stage.seconds());
    stage.restart();
  };
  model::Model m;
  m.params = o.params;
  m.provenance.seed = o.seed;
  m.provenance.created = model::utc_now_iso8601();
  const auto db = stack_features(corpus, use, o);
  std::vector<std::array<float, 3>> means;
  for (size_t i : use) {
    const int frame = static_cast<int>(m.provenance.files.size());
    m.frame_of.insert(m.frame_of.end(), corpus.frames[i].set.rows(), frame);
    means.insert(means.end(), corpus.means[i].begin(), corpus.means[i].end());
    m.provenance.files.push_back(corpus.files[i]);
    m.provenance.hashes.push_back(corpus.hashes[i]);
  }
  rep.images = m.provenance.files.size();
  rep.vectors = db->rows();
  // Segment pooling: the rows of a segment's windows are equal; the MST and the cut run over
  // one row per segment (the units) and every window takes its segment's label.
  const bool pooled = pools_segments(o.params);
  features::RowGroups groups;
  std::shared_ptr<const features::FeatureSet> units = db;
  if (pooled) {
    groups = features::group_equal_rows(*db);
    units = std::make_shared<features::FeatureSet>(db->subset(groups.first));
    util::log().info("segments: {} segment vectors from {} windows", units->rows(), db->rows());
    util::require(base == nullptr, "learn_percepts", "a base MST is over windows, not segments");
    util::require(units->rows() >= 2, "--segment-pool", "fewer than two segments in the training images");
  }

  // --percept-rows distinct: the MST and the cut run over the distinctive units only; the
  // others stay unassigned (percepts/distinct.hpp).
  std::vector<size_t> kept;
  std::shared_ptr<const features::FeatureSet> clustered = units;
  if (o.percept_rows == "distinct") {
    check_stop();
    util::require(base == nullptr, "learn_percepts", "a base MST is over every vector, not the distinctive ones");
    std::vector<int32_t> unit_frame(units->rows());
    for (size_t u = 0; u < unit_frame.size(); ++u) unit_frame[u] = m.frame_of[pooled ? groups.first[u] : u];
    percepts::DistinctOptions dopt = o.distinct;
    dopt.threads = o.threads;
    const std::vector<int32_t> counts = percepts::matching_frames(*units, unit_frame, dopt);
    kept = percepts::distinct_rows(counts, use.size(), dopt.max_df);
    util::require(kept.size() >= 2, "--percept-rows distinct",
                  "fewer than two distinctive vectors in the training images (raise --distinct-df or --distinct-ratio)");
    clustered = std::make_shared<features::FeatureSet>(units->subset(kept));
    util::log().info("distinct: {} of {} vectors matched by at most {} other frames (ratio {:.3g})", kept.size(),
                     units->rows(), percepts::distinct_limit(use.size(), dopt.max_df), dopt.ratio);
    end_stage("distinct");
  }

  // MST (around base's edges between kept rows when given).
  check_stop();
  percepts::MstOptions mo = mst_options(o, *clustered);
  std::vector<percepts::MstEdge> forest;
  if (base) {
    util::require(o.core_k == 0, "--core-k", "a shared MST for folds needs the plain distance (core k 0)");
    std::map<size_t, size_t> fold_row;  // corpus frame -> its first row here
    size_t row = 0;
    for (size_t i : use) fold_row[i] = row, row += corpus.frames[i].set.rows();
    std::vector<uint32_t> keep;
    for (size_t i : base->frames) {
      const size_t rows = corpus.frames[i].set.rows();
      const auto it = fold_row.find(i);
      for (size_t r = 0; r < rows; ++r)
        keep.push_back(it == fold_row.end() ? percepts::kDropped : static_cast<uint32_t>(it->second + r));
    }
    util::require(keep.size() == base->mst.edges.size() + 1, "learn_percepts", "base MST of other frames");
    util::require(fold_row.size() == use.size(), "learn_percepts", "a frame is listed twice");
    // The cut property needs the fold's rows to be a subset of base's.
    const std::set<size_t> in_base(base->frames.begin(), base->frames.end());
    for (size_t i : use) util::require(in_base.count(i) == 1, "learn_percepts", "a frame outside the base MST");
    forest = percepts::restricted_forest(base->mst.edges, keep);
    mo.forced = &forest;
  }
  // --mst: the approximate tree for large sets (a base is the exact tree's: evaluate gives none then).
  const bool keypoints = o.params.keypoint_units();
  util::require(!keypoints || base == nullptr, "learn_percepts", "a base MST is over windows, not keypoints");
  const bool approx = uses_approx_mst(o, clustered->rows());
  if (approx) {
    util::require(o.core_k == 0, "--mst", "approx (auto above " + std::to_string(percepts::kAutoExactRows) +
                                              " vectors) needs the plain distance (--core-k 0)");
    util::require(base == nullptr, "learn_percepts", "a base MST goes with the exact tree");
  }
  const bool helper = o.knn_share && o.knn_share->part > 0;  // an MPI rank's share of the kNN graph only
  if (o.knn_share && !approx) {  // the exact tree is part 0's alone
    if (o.knn_share->release) o.knn_share->release();
    if (helper) {
      if (report) *report = rep;
      return m;
    }
  }
  percepts::ApproxMstOptions ao;
  ao.k = o.mst_k;
  ao.seed = o.seed;
  ao.share = o.knn_share;
  // The windows above and below a window are candidate neighbours when the frames share a grid.
  ao.grid_cols = corpus.frames[use.front()].grid.cols;
  for (size_t i : use)
    if (corpus.frames[i].grid.cols != ao.grid_cols || pooled || !kept.empty()) ao.grid_cols = 0;
  // Keypoint units: the training descriptors as bits, packed once for the MST and the model
  // (the MST packs its own only when it runs over a subset of them).
  std::shared_ptr<const std::vector<features::OrbBits>> db_bits;
  std::vector<features::OrbBits> subset_bits;
  const std::vector<features::OrbBits>* mst_bits = nullptr;
  if (keypoints) {
    db_bits = std::make_shared<const std::vector<features::OrbBits>>(features::pack_bits(*db, "the training keypoints"));
    mst_bits = db_bits.get();
    if (clustered.get() != db.get()) {
      subset_bits = features::pack_bits(*clustered, "learn_percepts");
      mst_bits = &subset_bits;
    }
  }
  const percepts::Mst mst = keypoints ? percepts::hamming_spanning_tree(*mst_bits, o.threads)
                            : approx  ? percepts::approximate_spanning_tree(*clustered, mo, ao)
                                      : percepts::minimum_spanning_tree(*clustered, mo);
  if (approx)
    util::log().info("mst: approximate (--mst {}, k {}): kNN graph {:.2f} s{}, {} pieces joined exactly, total weight {:.6g}",
                     o.mst, ao.k, mst.stats.knn_seconds,
                     o.knn_share && o.knn_share->parts > 1
                         ? " (its rows split over " + std::to_string(o.knn_share->parts) + " processes)"
                         : std::string(),
                     mst.stats.knn_pieces, mst.total_weight);
  else
    util::log().info("mst: exact ({}), total weight {:.6g}", keypoints ? "keypoint descriptors" : "--mst " + o.mst,
                     mst.total_weight);
  if (!mst.edges.empty()) {  // the distances --epsilon-merge is chosen from
    std::vector<double> w;
    w.reserve(mst.edges.size());
    for (const auto& e : mst.edges) w.push_back(e.weight);
    std::sort(w.begin(), w.end());
    auto q = [&](double f) { return w[static_cast<size_t>(f * double(w.size() - 1))]; };
    util::log().info("mst: edge weights: median {:.4g}, 90% {:.4g}, 99% {:.4g}, max {:.4g}", q(0.5), q(0.9), q(0.99),
                     w.back());
  }
  end_stage("mst");
  if (helper) {
    if (report) *report = rep;
    return m;
  }

  // Percepts.
  check_stop();
  percepts::ClusterOptions co = o.cluster;
  co.threads = o.threads;
  // Keypoint units: the cores alone; a unit reaches a core within join_factor x its longest edge
  // (Assignment::reach), at build and at runtime alike.
  percepts::Clustering cl = keypoints ? percepts::cut_tree(clustered->rows(), mst.edges, co)
                                      : percepts::cluster_percepts(*clustered, mst, co);
  if (keypoints && o.landmarks.enabled()) group_landmarks(corpus, use, m.frame_of, o.landmarks, cl);
  if (!kept.empty()) {  // the units left out of the clustering stay unassigned
    std::vector<int> per_unit(units->rows(), 0);
    for (size_t i = 0; i < kept.size(); ++i) per_unit[kept[i]] = cl.labels[i];
    cl.labels = std::move(per_unit);
  }
  if (pooled) {  // every window takes its segment's label
    std::vector<int> per_window(db->rows());
    for (size_t r = 0; r < per_window.size(); ++r) per_window[r] = cl.labels[groups.of[r]];
    util::log().info("segments: {} of {} segments unassigned", std::count(cl.labels.begin(), cl.labels.end(), 0),
                     cl.labels.size());
    cl.labels = std::move(per_window);
  }
  m.percepts = percepts::percept_table(*db, cl.labels, m.frame_of, means);
  m.labels.assign(cl.labels.begin(), cl.labels.end());
  m.assignment.gate_distance = cl.gate;
  m.assignment.max_df = o.max_df;
  m.assignment.min_persistence = o.min_persistence;
  if (keypoints)
    for (double scale : cl.core_scale) m.assignment.reach.push_back(co.join_factor * scale);
  m.assignment.match_ratio = o.match_ratio_used();
  for (int l : cl.labels) rep.unassigned += l == 0;
  util::log().info("percepts: {} percepts, {} of {} vectors unassigned, {} joined a core, gate {:.4g}", cl.clusters,
                   rep.unassigned, cl.labels.size(), cl.joined, cl.gate);
  end_stage("percepts");

  // Search tree.
  check_stop();
  m.tree_options = o.tree;
  m.tree_options.seed = o.seed;
  if (keypoints)
    m.keypoint_rows = db_bits;
  else
    m.database = db;
  if (!keypoints) {  // keypoint models search their descriptors exactly (Perceiver)
    index::SearchTree tree(db, cl.labels, m.tree_options);
    m.tree = tree.arrays();
    rep.tree_depth = tree.depth();
    rep.tree_nodes = tree.nodes();
  }
  end_stage("search tree");
  if (report) *report = rep;
  return m;
}

std::vector<std::string> training_files(const BuildOptions& o) {
  const auto files = select_keyframes(resolve_images(o.images), KeyframeSpec::parse(o.keyframes), o.on_bad_image);
  if (files.size() < 1) throw InputError("--keyframes " + o.keyframes + ": no frame was kept");
  return files;
}

size_t cache_feature_share(const BuildOptions& o, int part, int parts) {
  o.Check();
  util::require(!o.features_cache.empty(), "--features-cache", "is required to split the features over processes");
  util::require(parts >= 1 && part >= 0 && part < parts, "cache_feature_share", "needs 0 <= part < parts");
  const auto files = training_files(o);
  // The share's frames without an entry yet (an entry is checked when the build reads it).
  const FeatureCache cache(o.features_cache, o.params);
  std::vector<std::string> share, share_prints;
  for (size_t i = static_cast<size_t>(part); i < files.size(); i += static_cast<size_t>(parts)) {
    std::string print = util::file_fingerprint(files[i]);
    if (print.empty() || !fs::exists(cache.path_for(print))) {
      share.push_back(files[i]);
      share_prints.push_back(std::move(print));
    }
  }
  size_t extracted = 0;
  for (size_t at = 0; at < share.size(); at += 32) {  // a bounded batch of frames in memory
    const auto from = static_cast<std::ptrdiff_t>(at), to = static_cast<std::ptrdiff_t>(std::min(share.size(), at + 32));
    const std::vector<std::string> batch(share.begin() + from, share.begin() + to);
    const FeatureCorpus c = extract_corpus(batch, o.params, o.device, o.on_bad_image, false, o.features_cache,
                                           {share_prints.begin() + from, share_prints.begin() + to});
    extracted += c.frames.size() - c.cached;
  }
  return extracted;
}

model::Model build_model(const BuildOptions& o, BuildReport* report) {
  o.Check();
  util::Stopwatch stage;
  const auto files = training_files(o);
  // Refuse to overwrite a folder, and check the output folder before the long work.
  if (fs::is_directory(o.out)) throw InputError("--out: '" + o.out + "' is a folder");
  const fs::path out_parent = fs::path(o.out).parent_path();
  if (!out_parent.empty() && !fs::is_directory(out_parent))
    throw InputError("--out: folder '" + out_parent.string() + "' does not exist");

  // 1. Features.
  const FeatureCorpus corpus =
      extract_corpus(files, o.params, o.device, o.on_bad_image, !o.preview_dir.empty(), o.features_cache);
  BuildReport rep;
  rep.stages.push_back({"features", stage.seconds(), util::peak_rss_mib()});
  util::log().info("features: {:.2f} s", stage.seconds());

  // 2-4. MST, percepts, search tree.
  std::vector<size_t> all(corpus.frames.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  BuildReport learned;
  model::Model m = learn_percepts(corpus, all, o, &learned);
  if (o.knn_share && o.knn_share->part > 0) return m;  // a helper rank: no model of its own
  rep.images = learned.images;
  rep.vectors = learned.vectors;
  rep.unassigned = learned.unassigned;
  rep.tree_depth = learned.tree_depth;
  rep.tree_nodes = learned.tree_nodes;
  rep.stages.insert(rep.stages.end(), learned.stages.begin(), learned.stages.end());
  if (!o.names_csv.empty()) rename_percepts(m, o.names_csv);
  stage.restart();
  auto end_stage = [&](const std::string& name) {
    rep.stages.push_back({name, stage.seconds(), util::peak_rss_mib()});
    util::log().info("{}: {:.2f} s", name, stage.seconds());
    stage.restart();
  };

  const percepts::ClusterOptions& co = o.cluster;
  nlohmann::json opts = {{"images", o.images}, {"device", o.device}, {"seed", o.seed}, {"params", o.params.describe()},
                         {"cut", co.rule}, {"min_cluster_size", co.min_cluster_size}, {"min_cluster_rows", co.min_cluster_rows}, {"clusters", co.clusters},
                         {"join", co.join}, {"join_factor", co.join_factor}, {"unassigned", co.unassigned},
                         {"epsilon", co.epsilon}, {"max_df", o.max_df}, {"min_persistence", o.min_persistence}, {"match_ratio", o.match_ratio_used()},
                         {"landmark_share", o.landmarks.min_share}, {"landmark_radius", o.landmarks.radius}, {"percept_rows", o.percept_rows},
                         {"distinct_ratio", o.distinct.ratio}, {"distinct_df", o.distinct.max_df}, {"core_k", o.core_k}, {"mst", o.mst},
                         {"mst_k", o.mst_k}, {"mst_used", uses_approx_mst(o, rep.vectors) ? "approx" : "exact"},
                         {"branching", o.tree.branching}, {"leaf_size", o.tree.leaf_size}};

  // 5. Classifiers.
  if (o.classifiers.enabled()) {
    check_stop();
    train_classifiers(m, o.classifiers, o.perceive, o.seed, o.on_bad_image);
    opts["classifiers"] = {{"labels", o.classifiers.labels_csv}, {"target", o.classifiers.target_column},
                           {"wm_size", o.classifiers.wm_size}, {"epsilon", o.classifiers.epsilon},
                           {"alpha", o.classifiers.alpha}, {"train_trials", o.classifiers.train_trials},
                           {"wm_mode", o.classifiers.wm_mode}, {"baseline_input", o.classifiers.baseline_input},
                           {"svm_c", o.classifiers.svm_c}, {"baseline_threshold", o.classifiers.baseline_threshold},
                           {"wm_threshold", o.classifiers.wm_threshold}, {"wm_solver", o.classifiers.wm_solver},
                           {"wm_ridge", o.classifiers.wm_ridge}, {"wm_mean", o.classifiers.wm_mean}};
    end_stage("classifiers");
  }
  m.provenance.options = opts.dump();

  // 6. Write (atomic), then previews.
  check_stop();
  model::save_model(m, o.out);
  end_stage("write");
  if (!o.preview_dir.empty()) {
    util::make_dirs(o.preview_dir);
    size_t row = 0;
    for (size_t i = 0; i < corpus.images.size(); ++i) {
      const features::FrameFeatures& f = corpus.frames[i];
      const size_t n = f.set.rows();
      std::vector<int32_t> labels(m.labels.begin() + static_cast<long>(row), m.labels.begin() + static_cast<long>(row + n));
      row += n;
      const std::string name = fs::path(m.provenance.files[i]).stem().string() +
                               (m.params.keypoint_units() ? "_keypoints.png" : "_segmentation.png");
      // Checked and atomic: a full disk or a read-only folder ends in an Error naming the file.
      plot::write_png((fs::path(o.preview_dir) / name).string(),
                      m.params.keypoint_units() ? keypoint_image(m, corpus.images[i], f.points, labels)
                                                : segmentation_image(m, corpus.images[i], f.grid, labels));
    }
    end_stage("preview");
  }
  if (report) *report = rep;
  return m;
}

void rename_percepts(model::Model& m, const std::string& names_csv) {
  std::ifstream in(names_csv);
  if (!in) throw InputError("--names: cannot read " + names_csv);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line == "percept,name") continue;
    const auto comma = line.find(',');
    const std::string where = names_csv + ": line " + std::to_string(line_no);
    if (comma == std::string::npos) throw InputError(where + ": expected 'percept_NN,new_name'");
    const std::string from = line.substr(0, comma), to = line.substr(comma + 1);
    if (to.empty() || to.size() > 100 || to.find_first_of(",\"\n") != std::string::npos)
      throw InputError(where + ": bad new name '" + to + "'");
    model::Percept* hit = nullptr;
    for (auto& p : m.percepts) {
      if (p.name == to) throw InputError(where + ": name '" + to + "' is already taken");
      if (p.name == from) hit = &p;
    }
    if (!hit) throw InputError(where + ": no percept named '" + from + "'");
    hit->name = to;
  }
}

void train_classifiers(model::Model& m, const ClassifierOptions& o, const PerceiveOptions& perceive, uint64_t seed,
                       io::OnBadImage on_bad_image) {
  o.Check();
  const io::LabelTable table = io::read_labels(o.labels_csv, on_bad_image == io::OnBadImage::Fail);
  const std::vector<int> labels = table.binary_column(o.target_column);
  Perceiver perceiver(m, perceive);
  std::vector<wm::VotingImage> images;
  {
    util::Progress progress("classifier images", table.paths.size());
    for (size_t i = 0; i < table.paths.size(); ++i) {
      check_stop();
      cv::Mat img;
      try {
        img = io::load_image(table.paths[i]);
      } catch (const InputError& e) {
        if (on_bad_image == io::OnBadImage::Fail) throw;
        util::log().warn("skipping {}", e.what());
        continue;
      }
      const Perception p = perceiver.perceive(img, table.paths[i]);
      images.push_back({perceiver.chunk_percepts(p), labels[i] == 1, Perceiver::chunk_areas(p)});
      progress.step();
    }
    progress.done();
  }
  train_classifiers_on(m, images, o, seed);
  m.chunks = {perceive.blobs.connectivity, perceive.blobs.min_blob_size, perceive.blobs.merge_percepts,
              perceive.max_chunks};
}

wm::VotingOptions voting_options(const std::vector<std::string>& percepts, const ClassifierOptions& o, uint64_t seed) {
  wm::VotingOptions vo;
  const wm::Mode mode = wm::mode_from_string(o.wm_mode, "--wm-mode");
  vo.set_mode(mode);  // the mode's learning changes and replay; the options below on top
  vo.wm.capacity = o.wm_size;
  vo.wm.epsilon = o.epsilon;
  vo.wm.alpha = o.alpha;
  if (mode == wm::Mode::kFaithful) vo.wm.init_mean = o.init_mean;
  vo.wm.seed = seed;
  if (o.separate_start_unit) vo.wm.separate_start_unit = true;
  vo.train_trials = o.train_trials;
  vo.seed = seed;
  vo.percepts = percepts;
  vo.area_levels = o.wm_area_levels;
  vo.wm.or_code = wm::or_code_from_string(o.wm_or_code, "--wm-or-code");
  vo.test_prior = o.test_prior();
  vo.rules.rule = wm::vote_rule_from_string(o.vote_rule(), "--wm-vote-rule");
  vo.rules.full_information = o.full_information();
  vo.rules.frame_mean = o.wm_mean == "frame" && vo.rules.rule == wm::VoteRule::kJoint;  // the joint rule's only
  // The joint rule teaches its terms once a trial, and a replayed trial teaches only the held
  // content, whose updates moved no protocol's figures by more than 0.002 (one revisit place by
  // 0.01; docs/results/wm-learning.md, sixteenth round) while taking 95% of the training: no replay.
  if (vo.rules.rule == wm::VoteRule::kJoint) vo.train_passes = 1;
  vo.joint_lstd_ridge = o.wm_solver == "lstd" ? o.wm_ridge : 0.0;
  return vo;
}

int train_trials_for(int requested, const std::vector<wm::VotingImage>& images) {
  size_t targets = 0;
  for (const auto& im : images) targets += im.target;
  util::require(targets > 0 && targets < images.size(), "voting images",
                "need at least one target and one non-target image");
  if (requested > 0) return requested;
  const size_t larger = std::max(targets, images.size() - targets);
  return static_cast<int>(std::clamp<size_t>(2 * larger, kPaperTrainTrials, 1000000));
}

namespace {

// Which classifiers a training run makes: all three for a model; a cross-validation fold trains
// only those whose threshold it is to set.
struct Trainees {
  bool wm = true, baselines = true;
};

// Whether the WM's margin threshold is cross-validated: asked for, and a summed rule (the count
// rule has no margin).
bool cross_validates_wm(const ClassifierOptions& o, wm::VoteRule rule) {
  return o.wm_threshold == "cv" && rule != wm::VoteRule::kCount;
}

VotingClassifiers train_classifiers(const std::vector<std::string>& percepts,
                                    const std::vector<wm::VotingImage>& images, const ClassifierOptions& o,
                                    uint64_t seed, const std::vector<double>& idf, Trainees which);

}  // namespace

BaselineThresholds cross_validated_thresholds(const std::vector<std::string>& percepts,
                                              const std::vector<wm::VotingImage>& images, const wm::VotingOptions& vo,
                                              const ClassifierOptions& o, const std::vector<double>& idf, uint64_t seed) {
  const std::vector<size_t> trained = wm::voting_schedule(images, vo).train;
  std::vector<size_t> cls[2];  // the distinct images trained on, of each class, in file order
  {
    std::vector<uint8_t> seen(images.size(), 0);
    for (size_t i : trained) seen.at(i) = 1;
    for (size_t i = 0; i < images.size(); ++i)
      if (seen[i]) cls[images[i].target].push_back(i);
  }
  BaselineThresholds r;
  const size_t k = std::min<size_t>({5, cls[0].size(), cls[1].size()});
  if (k < 2) return r;
  std::vector<int> fold(images.size(), -1);
  for (const auto& c : cls)
    for (size_t j = 0; j < c.size(); ++j) fold[c[j]] = static_cast<int>(j * k / c.size());
  // Each fold trains as the full set does (the same number of trials), its thresholds as fitted.
  ClassifierOptions fo = o;
  fo.baseline_threshold = "fitted";
  fo.wm_threshold = "fitted";
  fo.train_trials = vo.train_trials;
  const Trainees which{cross_validates_wm(o, vo.rules.rule), o.baseline_threshold == "cv"};
  std::vector<double> pct_scores, svm_scores, wm_scores;
  std::vector<bool> labels;
  for (size_t f = 0; f < k; ++f) {
    std::vector<wm::VotingImage> sub;
    std::vector<size_t> held;
    for (size_t i = 0; i < images.size(); ++i) {
      if (fold[i] == int(f)) held.push_back(i);
      else if (fold[i] >= 0) sub.push_back(images[i]);
    }
    VotingClassifiers c = train_classifiers(percepts, sub, fo, seed, idf, which);
    c.voter.set_learning(false);
    c.voter.wm().set_epsilon(0.0);
    for (size_t i : held) {
      if (which.baselines) {
        const auto x = baselines::input_vector(images[i], percepts, o.baseline_input, idf);
        pct_scores.push_back(c.perceptron.net(x));
        svm_scores.push_back(c.svm.decision(x));
      }
      if (which.wm) wm_scores.push_back(c.voter.vote(images[i].percepts, images[i].areas).margin);
      labels.push_back(images[i].target);
    }
  }
  if (which.baselines) {
    r.perceptron = baselines::balanced_threshold(pct_scores, labels, 0.0);
    r.svm = baselines::balanced_threshold(svm_scores, labels, 0.0);
  }
  if (which.wm) r.wm = baselines::balanced_threshold(wm_scores, labels, 0.0);
  r.folds = static_cast<int>(k);
  return r;
}

VotingClassifiers train_voting_classifiers(const std::vector<std::string>& percepts,
                                           const std::vector<wm::VotingImage>& images, const ClassifierOptions& o,
                                           uint64_t seed, const std::vector<double>& idf) {
  return train_classifiers(percepts, images, o, seed, idf, Trainees{});
}

namespace {

VotingClassifiers train_classifiers(const std::vector<std::string>& percepts,
                                    const std::vector<wm::VotingImage>& images, const ClassifierOptions& o,
                                    uint64_t seed, const std::vector<double>& idf, Trainees which) {
  util::Stopwatch clock;
  wm::VotingOptions vo = voting_options(percepts, o, seed);
  vo.train_trials = train_trials_for(o.train_trials, images);
  const wm::VotingSchedule schedule = wm::voting_schedule(images, vo);
  VotingClassifiers c{wm::Voter(vo.percepts, vo.wm, vo.state_value, wm::area_levels(images, vo.percepts, vo.area_levels),
                                vo.rules),
                       baselines::Perceptron(vo.percepts), baselines::LinearSvm(vo.percepts, {o.svm_c})};
  if (!idf.empty()) c.voter.set_term_idf(idf);  // the joint rule's term weights
  std::vector<std::vector<double>> xs(images.size());  // each image's code, made once
  std::vector<bool> ys;
  for (size_t i : schedule.train) {
    const auto& img = images[i];
    if (which.wm) {
      const wm::Vote v = c.voter.vote(img.percepts, img.areas);
      c.correct_while_training += v.target == img.target;
      c.voter.feedback(img.target);
    }
    if (!which.baselines) continue;
    if (xs[i].empty()) xs[i] = baselines::input_vector(img, vo.percepts, o.baseline_input, idf);
    c.perceptron.train(xs[i], img.target);
    ys.push_back(img.target);
  }
  if (which.wm) {
    // Replay (the reliable mode): the WM sees the training trials again; the baselines once.
    for (int pass = 1; pass < vo.train_passes; ++pass)
      for (size_t i : schedule.train) {
        c.voter.vote(images[i].percepts, images[i].areas);
        c.voter.feedback(images[i].target, true);  // replayed
      }
    c.voter.flush();
    if (!std::isnan(vo.test_prior)) c.voter.wm().rebase_prior(vo.test_prior);
    if (vo.joint_lstd_ridge > 0.0 && vo.rules.rule == wm::VoteRule::kJoint) {
      std::vector<const wm::VotingImage*> trials;
      for (size_t i : schedule.train) trials.push_back(&images[i]);
      const wm::Voter::LstdFit fit = c.voter.fit_joint_lstd(trials, vo.joint_lstd_ridge);
      util::log().debug("classifiers: least-squares TD over {} trials, {} types, {} iterations, residual {:.1e}",
                        trials.size(), fit.types, fit.iterations, fit.residual);
    }
  }
  const double wm_s = clock.seconds();
  clock.restart();
  if (which.baselines) c.svm.train(xs, schedule.train, ys);
  util::log().debug("classifiers: WM and perceptron {:.2f} s, SVM {:.2f} s ({} trials x {} percepts)", wm_s,
                    clock.seconds(), schedule.train.size(), vo.percepts.size());
  const bool wm_cv = cross_validates_wm(o, vo.rules.rule);
  if (o.baseline_threshold == "cv" || wm_cv) {
    const BaselineThresholds t = cross_validated_thresholds(vo.percepts, images, vo, o, idf, seed);
    if (o.baseline_threshold == "cv") {
      c.perceptron.shift_bias(-t.perceptron);
      c.svm.shift_bias(-t.svm);
    }
    if (wm_cv) c.voter.set_margin_threshold(t.wm);
  }
  c.trials = vo.train_trials;
  return c;
}

}  // namespace

void train_classifiers_on(model::Model& m, const std::vector<wm::VotingImage>& images, const ClassifierOptions& o,
                          uint64_t seed) {
  VotingClassifiers c = train_voting_classifiers(m.percept_names(), images, o, seed, m.idf_weights());
  util::log().info("classifiers trained on {} trials over {} images (WM correct while training: {})",
                   c.trials, images.size(), c.correct_while_training);
  m.voter = std::move(c.voter);
  m.perceptron = std::move(c.perceptron);
  m.svm = std::move(c.svm);
  m.target_column = o.target_column;
  m.baseline_input = o.baseline_input;
  m.chunks = model::ChunkSettings{};  // the paper's blobs unless train_classifiers says more
}

}  // namespace wmscene::pipeline
