// End to end on small rendered hallways: build-model (library call) -> model file ->
// Runtime::process, classifier training, online learning and the trained model round trip.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>

#include "baselines/baselines.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "model/model.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/cli_options.hpp"
#include "pipeline/runtime.hpp"
#include "sim/presets.hpp"
#include "util/error.hpp"
#include "expect_input_error.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

class EndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::path(WMSCENE_BINARY_DIR) / "test-data" / "e2e";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    sim::write_preset("percepts", (dir_ / "percepts").string(), 3, {240, 160});
    sim::write_preset("exp2", (dir_ / "exp2").string(), 3, {240, 160});
    pipeline::BuildOptions o;
    o.images = (dir_ / "percepts" / "train").string();
    o.out = (dir_ / "model.h5").string();
    o.seed = 3;
    o.classifiers.labels_csv = (dir_ / "exp2" / "labels.csv").string();
    o.classifiers.target_column = "target";
    o.classifiers.wm_size = 1;
    o.preview_dir = (dir_ / "preview").string();
    model_ = new model::Model(pipeline::build_model(o, &report_));
  }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }
  static fs::path dir_;
  static model::Model* model_;
  static pipeline::BuildReport report_;
};
fs::path EndToEnd::dir_;
model::Model* EndToEnd::model_ = nullptr;
pipeline::BuildReport EndToEnd::report_;

// The runtime over the model's first training frame: how many of its windows get the label the
// model stored for them, of how many.
std::pair<size_t, size_t> first_frame_labels_agree(const model::Model& m) {
  pipeline::Runtime rt(m, pipeline::RuntimeOptions{});
  const pipeline::FrameResult r = rt.process(io::load_image(m.provenance.files[0]), "train0");
  size_t same = 0;
  const size_t n = r.perception.labels.labels.size();
  for (size_t w = 0; w < n; ++w) same += r.perception.labels.labels[w] == m.labels[w];
  return {same, n};
}

}  // namespace

TEST_F(EndToEnd, BuildWritesAValidModelWithPercepts) {
  EXPECT_EQ(report_.images, 20u);
  EXPECT_EQ(report_.vectors, model_->database->rows());
  EXPECT_GT(model_->percepts.size(), 1u);
  const model::Model loaded = model::load_model((dir_ / "model.h5").string());
  EXPECT_EQ(loaded.labels, model_->labels);
  EXPECT_EQ(loaded.tree.members, model_->tree.members);
  EXPECT_EQ(loaded.percepts.size(), model_->percepts.size());
  ASSERT_TRUE(loaded.voter.has_value());
  ASSERT_TRUE(loaded.perceptron.has_value());
  ASSERT_TRUE(loaded.svm.has_value());
  EXPECT_EQ(loaded.target_column, "target");
  EXPECT_EQ(loaded.provenance.files.size(), 20u);
  int64_t sizes = 0;
  for (const auto& p : loaded.percepts) sizes += p.size;
  size_t assigned = 0;
  for (int l : loaded.labels) assigned += l != 0;
  EXPECT_EQ(static_cast<size_t>(sizes), assigned);
  EXPECT_TRUE(fs::exists(dir_ / "preview" / "train_0000_segmentation.png"));
}

TEST_F(EndToEnd, RuntimeLabelsTrainingWindowsLikeTheDatabase) {
  // A training frame's own windows are in the database: the tree's label of each must equal
  // the stored label for (nearly) all windows (approximate search: allow 2%).
  pipeline::RuntimeOptions ro;
  pipeline::Runtime rt(*model_, ro);
  const cv::Mat img = io::load_image(model_->provenance.files[0]);
  const pipeline::FrameResult r = rt.process(img, "train0");
  size_t same = 0, n = r.perception.labels.labels.size();
  for (size_t w = 0; w < n; ++w) same += r.perception.labels.labels[w] == model_->labels[w];
  EXPECT_GE(same, static_cast<size_t>(0.98 * n));
  const auto j = rt.to_json(r);
  for (const char* key : {"frame", "source", "decision", "votes", "chunks", "wm", "ms"}) EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["chunks"].size(), r.perception.chunks.size());
  const cv::Mat ov = rt.overlay(img, r);
  EXPECT_EQ(ov.size(), img.size());
  // A windows model votes by the paper's count (with the reliable mode's full information); the
  // same memory with the summed vote reports the margin its decision came from.
  ASSERT_TRUE(model_->voter.has_value());
  EXPECT_EQ(model_->voter->rules().rule, wm::VoteRule::kCount);
  EXPECT_TRUE(model_->voter->rules().full_information);
  EXPECT_FALSE(j["votes"].contains("margin"));
  model::Model summed = *model_;
  const wm::Voter& v = *model_->voter;
  summed.voter = wm::Voter::from_stored(v.wm(), v.percepts(), v.state_value(), v.area_levels(),
                                        wm::VoterRules{wm::VoteRule::kSum, true}, "summed");
  pipeline::Runtime rs(summed, ro);
  const pipeline::FrameResult sr = rs.process(img, "train0");
  const auto js = rs.to_json(sr);
  ASSERT_TRUE(js["votes"].contains("margin"));
  EXPECT_EQ(js["votes"]["margin"].get<double>(), sr.vote.margin);
  if (!sr.chunk_percepts.empty()) {  // the lead: the chunk whose term pushed hardest toward the decision
    ASSERT_TRUE(js["votes"].contains("lead"));
    const auto lead = static_cast<size_t>(js["votes"]["lead"]["blob"].get<int64_t>());
    ASSERT_LT(lead, sr.chunk_percepts.size());
    EXPECT_EQ(js["votes"]["lead"]["percept"], sr.chunk_percepts[lead]);
    EXPECT_EQ(js["votes"]["lead"]["term"].get<double>(), sr.vote.lead_term);
    EXPECT_EQ(sr.vote.lead_term > 0, sr.vote.target) << "a target vote's lead term is its largest, and the sum is > 0";
  }
  EXPECT_EQ(js["decision"] == "target", sr.vote.margin > 0);
  // The joint rule's term weights: the runtime gives a loaded voter the model's idf.
  model::Model joint = *model_;
  joint.voter = wm::Voter::from_stored(v.wm(), v.percepts(), v.state_value(), v.area_levels(),
                                       wm::VoterRules{wm::VoteRule::kJoint, false}, "joint");
  ASSERT_TRUE(joint.voter->term_idf().empty());
  pipeline::Runtime rj(joint, ro);
  const pipeline::FrameResult jr = rj.process(img, "train0");
  EXPECT_TRUE(jr.vote.summed);
  EXPECT_EQ(rj.model().voter->term_idf(), model_->idf_weights(v.percepts()));
  EXPECT_EQ(model_->idf_weights(v.percepts()).size(), v.percepts().size());
  EXPECT_THROW(model_->idf_weights({"no such percept"}), util::InputError);
}

// The recommended settings (coarse achromatic bins) travel through the model file: the
// runtime extracts with them, so a training frame's windows get their stored labels back.
TEST_F(EndToEnd, CoarseAchromaticBinsTravelThroughTheModel) {
  pipeline::BuildOptions o;
  o.images = (dir_ / "percepts" / "train").string();
  o.out = (dir_ / "model-coarse.h5").string();
  o.seed = 3;
  features::parse_bins("10x5x5", o.params);
  o.params.achromatic = true;
  o.cluster.min_cluster_size = 0.005;
  pipeline::build_model(o, nullptr);
  const model::Model m = model::load_model(o.out);
  EXPECT_TRUE(m.params.achromatic);
  EXPECT_EQ(m.params.hist_bins(), 250);
  EXPECT_EQ(m.database->hist_bins, 250);
  EXPECT_GT(m.percepts.size(), 1u);
  const auto [same, n] = first_frame_labels_agree(m);
  EXPECT_GE(same, static_cast<size_t>(0.98 * n));
}

// Segment pooling: build-model clusters one vector per segment; every window of a segment
// takes its segment's label, and the runtime gives a training frame its stored labels back.
TEST_F(EndToEnd, PooledSegmentsAreClusteredAsOneVectorEach) {
  pipeline::BuildOptions o;
  o.images = (dir_ / "percepts" / "train").string();
  o.out = (dir_ / "model-pooled.h5").string();
  o.seed = 3;
  o.params.segments = "graph";
  o.params.segment.pool = "segment";
  o.cluster.min_cluster_size = 0.02;
  pipeline::BuildReport rep;
  pipeline::build_model(o, &rep);
  const model::Model m = model::load_model(o.out);
  EXPECT_EQ(m.params.segment.pool, "segment");
  ASSERT_EQ(m.labels.size(), m.database->rows());
  const features::RowGroups g = features::group_equal_rows(*m.database);
  EXPECT_LT(g.first.size() * 10, m.database->rows()) << "segments, not windows";
  for (size_t r = 0; r < m.labels.size(); ++r)
    ASSERT_EQ(m.labels[r], m.labels[g.first[g.of[r]]]) << "row " << r << " has another label than its segment";
  EXPECT_GT(m.percepts.size(), 1u);
  const auto [same, n] = first_frame_labels_agree(m);
  EXPECT_EQ(same, n) << "a training frame's segments are in the database";
}

// The runtime makes its chunks as the model's classifiers were trained (model::ChunkSettings),
// unless told otherwise: one chunk per percept present here, every blob with chunks_from_model
// off and the paper's chunk sets asked for; a model without classifiers takes the runtime's own
// (the defaults build-model trains with: the 3 blobs of largest area x idf).
TEST_F(EndToEnd, RuntimeMakesChunksAsTheModelWasTrained) {
  model::Model m = *model_;
  ASSERT_TRUE(m.voter);
  m.chunks.merge_percepts = true;
  m.chunks.max_chunks = 0;
  const cv::Mat img = io::load_image(m.provenance.files[0]);
  pipeline::Runtime rt(m, pipeline::RuntimeOptions{});
  const pipeline::FrameResult r = rt.process(img, "train0");
  std::set<int32_t> seen;
  for (const auto& c : r.perception.chunks) EXPECT_TRUE(seen.insert(c.percept).second) << "percept " << c.percept << " twice";
  pipeline::RuntimeOptions own;
  own.chunks_from_model = false;
  own.perceive.max_chunks = 0;
  pipeline::Runtime blobs(m, own);
  const size_t every_blob = blobs.process(img, "train0").perception.chunks.size();
  EXPECT_GT(every_blob, r.perception.chunks.size());
  ASSERT_GT(every_blob, 3u);
  // Without classifiers the model's (absent) chunk settings are not used: the defaults are.
  m.voter.reset();
  m.perceptron.reset();
  m.svm.reset();
  pipeline::Runtime untrained(m, pipeline::RuntimeOptions{});
  const pipeline::FrameResult u = untrained.process(img, "train0");
  pipeline::RuntimeOptions defaults;
  defaults.chunks_from_model = false;
  const pipeline::FrameResult d = pipeline::Runtime(m, defaults).process(img, "train0");
  ASSERT_EQ(u.perception.chunks.size(), 3u);
  ASSERT_EQ(d.perception.chunks.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(u.perception.chunks[i].percept, d.perception.chunks[i].percept);
    EXPECT_EQ(u.perception.chunks[i].area, d.perception.chunks[i].area);
  }
}

TEST_F(EndToEnd, OnlineLearningChangesTheMemoryAndSavesWhole) {
  pipeline::RuntimeOptions ro;
  ro.learn = true;
  pipeline::Runtime rt(*model_, ro);
  const auto before = model_->voter->wm().top_codes(5);
  const io::LabelTable t = io::read_labels((dir_ / "exp2" / "labels.csv").string());
  const auto y = t.binary_column("target");
  for (size_t i = 0; i < 6; ++i) rt.process(io::load_image(t.paths[i]), t.paths[i], y[i] == 1);
  const model::Model& after = rt.model();
  const auto now = after.voter->wm().top_codes(5);
  bool changed = false;
  for (size_t i = 0; i < std::min(before.size(), now.size()); ++i) changed |= before[i].weight != now[i].weight;
  EXPECT_TRUE(changed);
  const std::string path = (dir_ / "learned.h5").string();
  model::save_model(after, path);
  const model::Model back = model::load_model(path);
  const auto reread = back.voter->wm().top_codes(5);
  ASSERT_EQ(reread.size(), now.size());
  for (size_t i = 0; i < now.size(); ++i) EXPECT_DOUBLE_EQ(reread[i].weight, now[i].weight);
}

TEST_F(EndToEnd, SameSeedSameModel) {
  pipeline::BuildOptions o;
  o.images = (dir_ / "percepts" / "train").string();
  o.out = (dir_ / "again.h5").string();
  o.seed = 3;
  const model::Model again = pipeline::build_model(o);
  EXPECT_EQ(again.labels, model_->labels);
  EXPECT_EQ(again.tree.centre, model_->tree.centre);
  EXPECT_EQ(again.tree.members, model_->tree.members);
}

TEST_F(EndToEnd, FrameSmallerThanTheModelWindowIsAnInputError) {
  pipeline::Runtime rt(*model_, pipeline::RuntimeOptions{});
  EXPECT_THROW(rt.process(cv::Mat(10, 10, CV_8UC3, cv::Scalar(1, 2, 3)), "tiny"), util::InputError);
}

// --train-trials 0 (auto, the default): the paper's 80 on a small pass, 2 x the larger class
// on a long one, so the alternation reaches every labelled image; a number given is kept. The
// classifiers run that many trials, and on a long pass the last images of each class are
// trained on (with 80 trials only the first 40 of each class were).
TEST(ClassifierDefaults, AutoTrainingTrialsReachEveryLabelledImage) {
  auto pass = [](int targets, int others) {
    std::vector<wm::VotingImage> images;
    for (int i = 0; i < targets + others; ++i) {
      const bool t = i < targets;
      images.push_back({{t ? "t" + std::to_string(i) : "o" + std::to_string(i)}, t, {1.0}});
    }
    return images;
  };
  EXPECT_EQ(pipeline::ClassifierOptions{}.train_trials, 0);
  EXPECT_EQ(pipeline::train_trials_for(0, pass(6, 34)), 80);   // the revisit passes, the real frames
  EXPECT_EQ(pipeline::train_trials_for(0, pass(40, 3)), 80);
  EXPECT_EQ(pipeline::train_trials_for(0, pass(41, 3)), 82);
  EXPECT_EQ(pipeline::train_trials_for(0, pass(274, 626)), 1252);  // a 900-frame drive
  EXPECT_EQ(pipeline::train_trials_for(50, pass(274, 626)), 50);
  test_support::expect_input_error([&] { pipeline::train_trials_for(0, pass(0, 5)); }, "voting images", "no target");
  pipeline::ClassifierOptions o;
  o.labels_csv = "labels.csv";
  o.target_column = "target";
  EXPECT_NO_THROW(o.Check());
  o.train_trials = 1;
  test_support::expect_input_error([&] { o.Check(); }, "--train-trials", "one trial");
  o.train_trials = 0;
  const std::vector<wm::VotingImage> images = pass(60, 140);
  std::vector<std::string> vocab;
  for (const auto& im : images) vocab.push_back(im.percepts[0]);
  std::sort(vocab.begin(), vocab.end());
  const pipeline::VotingClassifiers c = pipeline::train_voting_classifiers(vocab, images, o, 1, std::vector<double>(vocab.size(), 1.0));
  EXPECT_EQ(c.trials, 280);
  // Each image's percept is its own: the SVM tells apart the last image of each class only if
  // it was trained on them (with 80 trials it would score them by its bias alone).
  auto x = [&](const wm::VotingImage& im) { return baselines::input_vector(im, vocab, o.baseline_input, std::vector<double>(vocab.size(), 1.0)); };
  EXPECT_TRUE(c.svm.predict(x(images[59])));
  EXPECT_FALSE(c.svm.predict(x(images[199])));
  EXPECT_TRUE(c.perceptron.predict(x(images[59])));
}

// --baseline-threshold cv: a minority class whose images share one weak percept ("door", a small
// area) and each carry one of their own. As trained, the SVM and the perceptron call a new
// target, unseen but for its door, non-target (the class sizes set their bias); held-out blocks
// of the training images show that, and the cross-validated thresholds call it target while a
// new non-target stays non-target. Only the biases move.
TEST(ClassifierDefaults, CrossValidatedThresholdsRecallAnUnseenMinorityImage) {
  std::vector<wm::VotingImage> images;
  std::vector<std::string> vocab = {"door", "wall"};
  for (int i = 0; i < 40; ++i) {
    const bool t = i % 8 == 3;  // 5 targets among 40
    const std::string own = "own" + std::to_string(100 + i);
    vocab.push_back(own);
    if (t) images.push_back({{"door", own, "wall"}, true, {0.1, 0.5, 0.4}});
    else images.push_back({{own, "wall"}, false, {0.5, 0.5}});
  }
  vocab.push_back("own_new");
  std::sort(vocab.begin(), vocab.end());
  pipeline::ClassifierOptions o;
  o.labels_csv = "labels.csv";
  o.target_column = "target";
  const std::vector<double> idf(vocab.size(), 1.0);
  const pipeline::VotingClassifiers fitted = pipeline::train_voting_classifiers(vocab, images, o, 1, idf);
  o.baseline_threshold = "cv";
  EXPECT_NO_THROW(o.Check());
  const pipeline::VotingClassifiers cv = pipeline::train_voting_classifiers(vocab, images, o, 1, idf);
  auto x = [&](const wm::VotingImage& im) { return baselines::input_vector(im, vocab, o.baseline_input, idf); };
  const wm::VotingImage new_target{{"door", "own_new", "wall"}, true, {0.1, 0.5, 0.4}};
  const wm::VotingImage new_other{{"own_new", "wall"}, false, {0.5, 0.5}};
  EXPECT_FALSE(fitted.svm.predict(x(new_target))) << "the set no longer shows the bias it is made for";
  EXPECT_TRUE(cv.svm.predict(x(new_target)));
  EXPECT_FALSE(cv.svm.predict(x(new_other)));
  EXPECT_TRUE(cv.perceptron.predict(x(new_target)));
  EXPECT_FALSE(cv.perceptron.predict(x(new_other))) << fitted.perceptron.net(x(new_target)) << " " << fitted.perceptron.net(x(new_other)) << " cv " << cv.perceptron.net(x(new_target)) << " " << cv.perceptron.net(x(new_other)) << " svm " << fitted.svm.decision(x(new_target)) << " " << fitted.svm.decision(x(new_other)) << " " << cv.svm.decision(x(new_target)) << " " << cv.svm.decision(x(new_other));
  EXPECT_EQ(cv.svm.weights(), fitted.svm.weights());
  EXPECT_EQ(cv.perceptron.weights(), fitted.perceptron.weights());
  EXPECT_NE(cv.svm.bias(), fitted.svm.bias());
  auto vo = [&](const std::vector<wm::VotingImage>& ims) {
    wm::VotingOptions v = pipeline::voting_options(vocab, o, 1);
    v.train_trials = pipeline::train_trials_for(0, ims);
    return v;
  };
  EXPECT_EQ(pipeline::cross_validated_thresholds(vocab, images, vo(images), o, idf, 1).folds, 5);
  // --wm-threshold cv (the default since 2026-12-24): the joint rule's margin threshold is the
  // folds' (the count rule has none); fitted keeps the rule's 0.
  EXPECT_EQ(pipeline::ClassifierOptions{}.wm_threshold, "cv");
  o.wm_vote_rule = "joint";
  o.wm_threshold = "fitted";
  EXPECT_EQ(pipeline::train_voting_classifiers(vocab, images, o, 1, idf).voter.rules().margin_threshold, 0.0);
  o.wm_threshold = "cv";
  pipeline::VotingClassifiers wm_cv = pipeline::train_voting_classifiers(vocab, images, o, 1, idf);
  const pipeline::BaselineThresholds t = pipeline::cross_validated_thresholds(vocab, images, vo(images), o, idf, 1);
  EXPECT_NE(t.wm, 0.0);
  EXPECT_EQ(wm_cv.voter.rules().margin_threshold, t.wm);
  EXPECT_NE(t.svm, 0.0);
  {  // The folds train only what is cross-validated; each threshold is the same as when both are.
    pipeline::ClassifierOptions only = o;
    only.baseline_threshold = "fitted";
    const pipeline::BaselineThresholds w = pipeline::cross_validated_thresholds(vocab, images, vo(images), only, idf, 1);
    EXPECT_EQ(w.wm, t.wm);
    EXPECT_EQ(w.svm, 0.0);
    EXPECT_EQ(w.perceptron, 0.0);
    only.baseline_threshold = "cv";
    only.wm_threshold = "fitted";
    const pipeline::BaselineThresholds b = pipeline::cross_validated_thresholds(vocab, images, vo(images), only, idf, 1);
    EXPECT_EQ(b.svm, t.svm);
    EXPECT_EQ(b.perceptron, t.perceptron);
    EXPECT_EQ(b.wm, 0.0);
  }
  wm_cv.voter.set_learning(false);
  EXPECT_TRUE(wm_cv.voter.vote(new_target.percepts, new_target.areas).target);
  EXPECT_FALSE(wm_cv.voter.vote(new_other.percepts, new_other.areas).target);
  o.wm_vote_rule = "count";
  EXPECT_EQ(pipeline::train_voting_classifiers(vocab, images, o, 1, idf).voter.rules().margin_threshold, 0.0);
  o.wm_vote_rule.reset();
  o.wm_threshold = "fitted";
  // One image of a class: no folds, no shift.
  std::vector<wm::VotingImage> one = {images[3], images[0], images[1]};
  const pipeline::BaselineThresholds none = pipeline::cross_validated_thresholds(vocab, one, vo(one), o, idf, 1);
  EXPECT_EQ(none.folds, 0);
  EXPECT_EQ(none.svm, 0.0);
  o.baseline_threshold = "median";
  test_support::expect_input_error([&] { o.Check(); }, "--baseline-threshold", "fitted or cv");
  o.baseline_threshold = "cv";
  o.wm_threshold = "zero";
  test_support::expect_input_error([&] { o.Check(); }, "--wm-threshold", "fitted or cv");
  o.wm_threshold = "cv";
  o.wm_solver = "exact";
  test_support::expect_input_error([&] { o.Check(); }, "--wm-solver", "lstd or online");
  o.wm_solver = "lstd";
  for (double bad : {0.0, -1.0, std::nan(""), 2e6}) {
    o.wm_ridge = bad;
    test_support::expect_input_error([&] { o.Check(); }, "--wm-ridge", "ridge out of range");
  }
  o.wm_ridge = 20.0;
  o.wm_mean = "window";
  test_support::expect_input_error([&] { o.Check(); }, "--wm-mean", "frame or chunks");
  o.wm_mean = "chunks";
  o.Check();
}

// The voter's rules reach the trained voter from the options (full information: the mode's
// unless given); bad values are refused by name.
TEST(ClassifierDefaults, TheVoterRulesComeFromTheOptions) {
  pipeline::ClassifierOptions o;
  o.labels_csv = "labels.csv";
  o.target_column = "target";
  const wm::VotingOptions reliable = pipeline::voting_options({"a", "b"}, o, 1);
  EXPECT_EQ(reliable.rules.rule, wm::VoteRule::kCount);
  EXPECT_EQ(reliable.train_passes, wm::kReliableTrainPasses) << "the count rule replays";
  {
    pipeline::ClassifierOptions j = o;
    j.wm_vote_rule = "joint";
    EXPECT_EQ(pipeline::voting_options({"a", "b"}, j, 1).train_passes, 1) << "the joint rule does not replay";
  }
  EXPECT_TRUE(reliable.rules.full_information) << "the reliable mode's";
  pipeline::ClassifierOptions faithful = o;
  faithful.wm_mode = "faithful";
  EXPECT_FALSE(pipeline::voting_options({"a", "b"}, faithful, 1).rules.full_information);
  faithful.wm_full_information = true;  // --wm-full-information on over the mode
  EXPECT_TRUE(pipeline::voting_options({"a", "b"}, faithful, 1).rules.full_information);
  o.wm_full_information = false;
  EXPECT_FALSE(pipeline::voting_options({"a", "b"}, o, 1).rules.full_information);
  o.wm_vote_rule = "sum";
  o.wm_full_information = true;
  EXPECT_NO_THROW(o.Check());
  std::vector<wm::VotingImage> images;
  for (int i = 0; i < 8; ++i) images.push_back({{i % 2 ? "a" : "b", "c"}, i % 2 == 1, {}});
  o.baseline_input = "presence";
  const auto trained = pipeline::train_voting_classifiers({"a", "b", "c"}, images, o, 1);
  EXPECT_EQ(trained.voter.rules().rule, wm::VoteRule::kSum);
  EXPECT_FALSE(trained.voter.rules().frame_mean) << "the frame mean is the joint rule's only";
  EXPECT_TRUE(trained.voter.term_idf().empty()) << "no idf given";
  {
    pipeline::ClassifierOptions j = o;
    j.wm_vote_rule = "joint";
    const auto joint = pipeline::train_voting_classifiers({"a", "b", "c"}, images, j, 1, {0.7, 0.7, 0.0});
    EXPECT_EQ(joint.voter.rules().rule, wm::VoteRule::kJoint);
    EXPECT_TRUE(joint.voter.rules().frame_mean) << "--wm-mean frame, the default";
    j.wm_mean = "chunks";
    EXPECT_FALSE(pipeline::voting_options({"a", "b", "c"}, j, 1).rules.frame_mean);
    // One episode a training trial (80), none replayed; the sum rule above replays them.
    EXPECT_EQ(joint.voter.wm().episodes(), uint64_t(joint.trials));
    EXPECT_GT(trained.voter.wm().episodes(), uint64_t(trained.trials));
    EXPECT_EQ(joint.voter.term_idf(), (std::vector<double>{0.7, 0.7, 0.0}));
    auto f = joint.voter;
    f.set_learning(false);
    EXPECT_TRUE(f.vote({"a", "c"}).target);
    EXPECT_FALSE(f.vote({"b", "c"}).target);
  }
  EXPECT_TRUE(trained.voter.rules().full_information);
  auto frozen = trained.voter;
  frozen.set_learning(false);
  EXPECT_TRUE(frozen.vote({"a", "c"}).target);
  EXPECT_FALSE(frozen.vote({"b", "c"}).target);
  o.wm_vote_rule = "median";
  test_support::expect_input_error([&] { o.Check(); }, "--wm-vote-rule", "an unknown vote rule");
  EXPECT_TRUE(pipeline::parse_on_off("on", "--x"));
  EXPECT_FALSE(pipeline::parse_on_off("off", "--x"));
  test_support::expect_input_error([&] { pipeline::parse_on_off("yes", "--wm-full-information"); },
                                   "--wm-full-information", "parse_on_off('yes')");
}

// The test prior is the reliable mode's default in build-model / evaluate / the runtime's models
// and off in the faithful mode; "off" and a value parse, anything else is refused by name; the
// trained memory is the rebased one (its untried contents start at the prior, no spread).
TEST(ClassifierDefaults, TheReliableModeTrainsWithTheTestPriorTheFaithfulWithout) {
  pipeline::ClassifierOptions o;
  ASSERT_EQ(o.wm_mode, "reliable");
  EXPECT_EQ(o.test_prior(), pipeline::kReliableTestPrior);
  EXPECT_EQ(pipeline::voting_options({"a", "b"}, o, 1).test_prior, 0.5);
  o.labels_csv = "labels.csv";  // Check() checks enabled options only
  o.target_column = "target";
  EXPECT_NO_THROW(o.Check());
  pipeline::ClassifierOptions faithful = o;
  faithful.wm_mode = "faithful";
  EXPECT_NO_THROW(faithful.Check());
  EXPECT_TRUE(std::isnan(faithful.test_prior()));
  EXPECT_TRUE(std::isnan(pipeline::voting_options({"a", "b"}, faithful, 1).test_prior));
  faithful.wm_test_prior = 0.5;
  test_support::expect_input_error([&] { faithful.Check(); }, "--wm-test-prior", "a test prior with the faithful mode");
  EXPECT_TRUE(std::isnan(pipeline::parse_test_prior("off")));
  EXPECT_EQ(pipeline::parse_test_prior("0.3"), 0.3);
  for (const char* bad : {"", "x", "0.5x", "inf", "nan"})
    test_support::expect_input_error([&] { pipeline::parse_test_prior(bad); }, "--wm-test-prior",
                                "parse_test_prior('" + std::string(bad) + "')");

  std::vector<wm::VotingImage> images;
  for (int i = 0; i < 8; ++i) images.push_back({{i % 2 ? "a" : "b", "c"}, i % 2 == 1, {}});
  o.baseline_input = "presence";
  o.wm_size = 2;
  const auto trained = pipeline::train_voting_classifiers({"a", "b", "c", "d"}, images, o, 1);
  EXPECT_EQ(trained.voter.wm().options().init_mean, 0.5);
  EXPECT_EQ(trained.voter.wm().options().init_spread, 0.0);
  o.wm_test_prior = std::numeric_limits<double>::quiet_NaN();  // --wm-test-prior off
  const auto optimistic = pipeline::train_voting_classifiers({"a", "b", "c", "d"}, images, o, 1);
  EXPECT_GT(optimistic.voter.wm().options().init_mean, 0.9) << "the reliable mode's optimistic start";
  // A percept of the vocabulary no training image held: its contents were never tried, so
  // rebased they are worth the prior exactly, and optimistic they keep the start near 1 and
  // win the frame.
  auto rebased = trained.voter, start = optimistic.voter;
  rebased.set_learning(false);
  start.set_learning(false);
  const wm::Vote r = rebased.vote({"d"}), s0 = start.vote({"d"});
  EXPECT_EQ(r.value, 0.5) << "every content of the frame is untried (the empty one too)";
  EXPECT_GT(s0.value, 0.9);
  EXPECT_FALSE(s0.selected.empty());
}
