// model: the HDF5 model file round trip and hostile model files (every corruption must end in
// an InputError naming the field, never a crash); the features file round trip and corruption.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>

#include "features/extract.hpp"
#include "features/features_file.hpp"
#include "model/model.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/isolate.hpp"
#include "util/rng.hpp"

using namespace wmscene;
namespace fs = std::filesystem;
namespace h5 = util::h5;

namespace {

// A small model made from real features of a random image: three percepts by texture row
// order, the search tree built by the index module, an untrained voter.
model::Model small_model() {
  features::FeatureParams p;
  p.window = 15;
  p.shift = 10;
  cv::Mat img(60, 80, CV_8UC3);
  cv::theRNG().state = 7;
  cv::randu(img, 0, 255);
  const features::FrameFeatures f = features::extract_scalar(img, p);
  model::Model m;
  m.params = p;
  m.database = std::make_shared<features::FeatureSet>(f.set);
  const size_t rows = f.set.rows();
  for (size_t r = 0; r < rows; ++r) {
    m.labels.push_back(static_cast<int32_t>(r % 4));  // 0 = unassigned, 1..3
    m.frame_of.push_back(static_cast<int32_t>(r % 2));
  }
  for (int id = 1; id <= 3; ++id) {
    model::Percept q;
    q.id = id;
    q.name = "percept_0" + std::to_string(id);
    q.bgr = {static_cast<uint8_t>(10 * id), 20, 30};
    q.size = static_cast<int64_t>(rows / 4);
    q.frames = {0, 1};
    q.exemplar = id;
    m.percepts.push_back(q);
  }
  m.tree_options.branching = 3;
  m.tree_options.leaf_size = 4;
  m.tree_options.seed = 5;
  const index::SearchTree tree(m.database, std::vector<int>(m.labels.begin(), m.labels.end()), m.tree_options);
  m.tree = tree.arrays();
  m.provenance.files = {"a.jpg", "b.jpg"};
  m.provenance.hashes = {"0123456789abcdef", "fedcba9876543210"};
  m.provenance.seed = 9;
  m.provenance.options = "{\"window\":15}";
  wm::Options wo;
  wo.capacity = 2;
  m.voter.emplace(m.percept_names(), wo);
  m.target_column = "target";
  m.assignment.gate_distance = 0.75;
  m.assignment.max_df = 0.5;
  m.assignment.min_persistence = 0.6;
  m.baseline_input = "area";
  m.chunks = {8, 3, true, 5};
  return m;
}

// Every field of two models (the classifiers through their public state).
void expect_same_model(const model::Model& a, const model::Model& b) {
  EXPECT_TRUE(a.params == b.params);
  const auto &da = *a.database, &db = *b.database;
  EXPECT_EQ(da.hist_bins, db.hist_bins);
  EXPECT_EQ(da.texture_dims, db.texture_dims);
  EXPECT_EQ(da.window_pixels, db.window_pixels);
  EXPECT_EQ(da.hist_indptr, db.hist_indptr);
  EXPECT_EQ(da.hist_indices, db.hist_indices);
  EXPECT_EQ(da.hist_counts, db.hist_counts);
  EXPECT_EQ(da.texture, db.texture);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.frame_of, b.frame_of);
  ASSERT_EQ(a.percepts.size(), b.percepts.size());
  for (size_t i = 0; i < a.percepts.size(); ++i) {
    EXPECT_EQ(a.percepts[i].id, b.percepts[i].id);
    EXPECT_EQ(a.percepts[i].name, b.percepts[i].name);
    EXPECT_EQ(a.percepts[i].bgr, b.percepts[i].bgr);
    EXPECT_EQ(a.percepts[i].size, b.percepts[i].size);
    EXPECT_EQ(a.percepts[i].frames, b.percepts[i].frames);
    EXPECT_EQ(a.percepts[i].exemplar, b.percepts[i].exemplar);
  }
  EXPECT_EQ(a.tree.branching, b.tree.branching);
  EXPECT_EQ(a.tree.leaf_size, b.tree.leaf_size);
  EXPECT_EQ(a.tree.centre, b.tree.centre);
  EXPECT_EQ(a.tree.child_begin, b.tree.child_begin);
  EXPECT_EQ(a.tree.child_count, b.tree.child_count);
  EXPECT_EQ(a.tree.member_begin, b.tree.member_begin);
  EXPECT_EQ(a.tree.member_count, b.tree.member_count);
  EXPECT_EQ(a.tree.label, b.tree.label);
  EXPECT_EQ(a.tree.members, b.tree.members);
  EXPECT_EQ(a.tree_options.branching, b.tree_options.branching);
  EXPECT_EQ(a.tree_options.leaf_size, b.tree_options.leaf_size);
  EXPECT_EQ(a.tree_options.seed, b.tree_options.seed);
  EXPECT_EQ(a.tree_options.checks, b.tree_options.checks);
  ASSERT_EQ(a.voter.has_value(), b.voter.has_value());
  if (a.voter) {
    const wm::WorkingMemory &wa = a.voter->wm(), &wb = b.voter->wm();
    EXPECT_EQ(a.voter->percepts(), b.voter->percepts());
    EXPECT_TRUE(a.voter->rules() == b.voter->rules());
    EXPECT_EQ(wa.feature_names(), wb.feature_names());
    EXPECT_EQ(wa.options().capacity, wb.options().capacity);
    EXPECT_EQ(wa.options().chunk_size, wb.options().chunk_size);
    EXPECT_EQ(wa.options().seed, wb.options().seed);
    EXPECT_EQ(wa.options().alpha, wb.options().alpha);
    EXPECT_EQ(wa.options().separate_start_unit, wb.options().separate_start_unit);
    EXPECT_EQ(wa.changed_units(), wb.changed_units());
    ASSERT_EQ(wa.num_weights(), wb.num_weights());
    for (uint64_t g = 0; g < wa.num_weights(); ++g) ASSERT_EQ(wa.weight(g), wb.weight(g)) << g;
  }
  ASSERT_EQ(a.perceptron.has_value(), b.perceptron.has_value());
  if (a.perceptron) {
    EXPECT_EQ(a.perceptron->percepts(), b.perceptron->percepts());
    EXPECT_EQ(a.perceptron->weights(), b.perceptron->weights());
    EXPECT_EQ(a.perceptron->bias(), b.perceptron->bias());
  }
  ASSERT_EQ(a.svm.has_value(), b.svm.has_value());
  if (a.svm) {
    EXPECT_EQ(a.svm->weights(), b.svm->weights());
    EXPECT_EQ(a.svm->bias(), b.svm->bias());
  }
  EXPECT_EQ(a.target_column, b.target_column);
  EXPECT_EQ(a.provenance.files, b.provenance.files);
  EXPECT_EQ(a.provenance.hashes, b.provenance.hashes);
  EXPECT_EQ(a.provenance.seed, b.provenance.seed);
  EXPECT_EQ(a.provenance.tool_version, b.provenance.tool_version);
  EXPECT_EQ(a.provenance.created, b.provenance.created);
  EXPECT_EQ(a.provenance.options, b.provenance.options);
}

void expect_no_child_left() {
  errno = 0;
  EXPECT_EQ(waitpid(-1, nullptr, WNOHANG), -1) << "a child process is left";
  EXPECT_EQ(errno, ECHILD);
}


class ModelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("wmscene-model-" + std::to_string(getpid()));
    fs::create_directories(dir_);
    model_ = new model::Model(small_model());
    model::save_model(*model_, (dir_ / "good.h5").string());
  }
  static void TearDownTestSuite() {
    fs::remove_all(dir_);
    delete model_;
  }
  // A copy of the good model, changed by edit (root group of the file opened read-write).
  template <class F>
  static std::string mutated(const std::string& name, F&& edit) {
    const std::string p = (dir_ / name).string();
    fs::copy_file(dir_ / "good.h5", p, fs::copy_options::overwrite_existing);
    {
      h5::Handle f(H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
      EXPECT_TRUE(f.valid());
      edit(f.id());
    }
    return p;
  }
  // Replaces dataset group/name with data of the given dims.
  template <class T>
  static void replace(hid_t root, const std::string& group, const std::string& name, const std::vector<T>& data,
                      std::vector<hsize_t> dims = {}) {
    h5::Handle g(H5Gopen2(root, group.c_str(), H5P_DEFAULT));
    ASSERT_GE(H5Ldelete(g.id(), name.c_str(), H5P_DEFAULT), 0) << group << "/" << name;
    if (dims.empty()) dims = {data.size()};
    h5::write(g.id(), name, data, dims);
  }
  template <class T>
  static std::vector<T> read(const std::string& group, const std::string& name) {
    h5::Handle f = h5::open_file((dir_ / "good.h5").string());
    h5::Handle g = h5::open_group(f.id(), group, "good");
    return h5::read<T>(g.id(), name, "good", {h5::kAny});
  }
  // The InputError message of loading path; fails the test when it loads or throws otherwise.
  static std::string load_error(const std::string& p) {
    try {
      model::load_model(p);
    } catch (const util::InputError& e) {
      return e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << p << ": not an InputError: " << e.what();
      return "";
    }
    ADD_FAILURE() << p << ": loaded";
    return "";
  }
  static fs::path dir_;
  static model::Model* model_;
};
fs::path ModelTest::dir_;
model::Model* ModelTest::model_ = nullptr;

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

TEST_F(ModelTest, RoundTripKeepsEveryField) {
  const model::Model& a = *model_;
  const model::Model b = model::load_model((dir_ / "good.h5").string());
  EXPECT_TRUE(a.params == b.params);
  EXPECT_EQ(a.database->hist_indptr, b.database->hist_indptr);
  EXPECT_EQ(a.database->hist_indices, b.database->hist_indices);
  EXPECT_EQ(a.database->hist_counts, b.database->hist_counts);
  EXPECT_EQ(a.database->texture, b.database->texture);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.frame_of, b.frame_of);
  ASSERT_EQ(a.percepts.size(), b.percepts.size());
  for (size_t i = 0; i < a.percepts.size(); ++i) {
    EXPECT_EQ(a.percepts[i].name, b.percepts[i].name);
    EXPECT_EQ(a.percepts[i].bgr, b.percepts[i].bgr);
    EXPECT_EQ(a.percepts[i].size, b.percepts[i].size);
    EXPECT_EQ(a.percepts[i].frames, b.percepts[i].frames);
    EXPECT_EQ(a.percepts[i].exemplar, b.percepts[i].exemplar);
  }
  EXPECT_EQ(a.tree.centre, b.tree.centre);
  EXPECT_EQ(a.tree.child_begin, b.tree.child_begin);
  EXPECT_EQ(a.tree.members, b.tree.members);
  EXPECT_EQ(a.tree.label, b.tree.label);
  EXPECT_EQ(a.provenance.files, b.provenance.files);
  EXPECT_EQ(a.provenance.hashes, b.provenance.hashes);
  EXPECT_EQ(a.provenance.seed, b.provenance.seed);
  EXPECT_EQ(a.provenance.options, b.provenance.options);
  ASSERT_TRUE(b.voter);
  EXPECT_EQ(b.voter->percepts(), a.voter->percepts());
  EXPECT_EQ(b.target_column, "target");
  EXPECT_EQ(b.assignment.gate_distance, 0.75);
  EXPECT_EQ(b.assignment.max_df, 0.5);
  EXPECT_EQ(b.assignment.min_persistence, 0.6);
  EXPECT_EQ(b.baseline_input, "area");
  EXPECT_EQ(b.chunks.connectivity, 8);
  EXPECT_EQ(b.chunks.min_blob_size, 3);
  EXPECT_TRUE(b.chunks.merge_percepts);
  EXPECT_EQ(b.chunks.max_chunks, 5);
  // The loaded tree answers as the original: every database row finds its own label.
  const index::SearchTree t = b.search_tree();
  for (size_t r = 0; r < b.database->rows(); r += 7) EXPECT_EQ(t.search(*b.database, r).label, b.labels[r]);
}

TEST_F(ModelTest, SaveIsAtomicAndKeepsTheOldFileOnFailure) {
  const std::string p = (dir_ / "atomic.h5").string();
  std::ofstream(p) << "old bytes";
  model::Model bad = *model_;
  bad.database.reset();
  EXPECT_THROW(model::save_model(bad, p), util::Error);
  std::ifstream in(p);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), "old bytes");
  for (const auto& e : fs::directory_iterator(dir_)) EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos);
}

TEST_F(ModelTest, MissingEmptyTruncatedNotHdf5) {
  EXPECT_HAS(load_error((dir_ / "none.h5").string()), "none.h5");
  const std::string empty = (dir_ / "empty.h5").string();
  std::ofstream(empty).flush();
  EXPECT_HAS(load_error(empty), "empty.h5");
  std::ifstream in(dir_ / "good.h5", std::ios::binary);
  const std::string bytes(std::istreambuf_iterator<char>(in), {});
  for (const double keep : {0.1, 0.5, 0.9, 0.99}) {
    const std::string p = (dir_ / ("cut" + std::to_string(int(keep * 100)) + ".h5")).string();
    std::ofstream(p, std::ios::binary) << bytes.substr(0, static_cast<size_t>(bytes.size() * keep));
    EXPECT_HAS(load_error(p), p);
  }
  const std::string text = (dir_ / "text.h5").string();
  std::ofstream(text) << "file,target\n";
  EXPECT_HAS(load_error(text), "not an HDF5 file");
}

TEST_F(ModelTest, WrongFormatOrVersion) {
  EXPECT_HAS(load_error(mutated("fmt.h5", [](hid_t r) { h5::write_attr(r, "format", std::string("wmscene-features")); })),
             "'format'");
  EXPECT_HAS(load_error(mutated("ver.h5", [](hid_t r) { h5::write_attr(r, "format_version", int64_t(7)); })),
             "format_version 7");
  EXPECT_HAS(load_error(mutated("ver0.h5", [](hid_t r) { h5::write_attr(r, "format_version", int64_t(0)); })),
             "format_version 0");
  EXPECT_HAS(load_error(mutated("vertype.h5", [](hid_t r) { h5::write_attr(r, "format_version", std::string("1")); })),
             "format_version");
  EXPECT_HAS(load_error(mutated("nofmt.h5", [](hid_t r) { H5Adelete(r, "format"); })), "'format' is missing");
  EXPECT_HAS(load_error(mutated("window.h5", [](hid_t r) {
               h5::Handle g(H5Gopen2(r, "features", H5P_DEFAULT));
               h5::write_attr(g.id(), "window", int64_t(0));
             })),
             "window");
  EXPECT_HAS(load_error(mutated("nogroup.h5", [](hid_t r) { H5Ldelete(r, "tree", H5P_DEFAULT); })), "'tree'");
}

// Version 3 added /percepts/reach: a version 2 file without it loads with no per-percept bound;
// a version 3 file without it, or with a negative entry, is refused by name.
TEST_F(ModelTest, ReachAndTheVersionBeforeIt) {
  auto drop = [](hid_t r) {
    h5::Handle g(H5Gopen2(r, "percepts", H5P_DEFAULT));
    H5Ldelete(g.id(), "reach", H5P_DEFAULT);
  };
  const model::Model v2 = model::load_model(mutated("v2.h5", [&](hid_t r) {
    drop(r);
    h5::write_attr(r, "format_version", int64_t(2));
  }));
  EXPECT_TRUE(v2.assignment.reach.empty());
  EXPECT_EQ(v2.labels, model_->labels);
  EXPECT_HAS(load_error(mutated("v3bare.h5", drop)), "reach");
  EXPECT_HAS(load_error(mutated("v3neg.h5", [&](hid_t r) {
               drop(r);
               h5::Handle g(H5Gopen2(r, "percepts", H5P_DEFAULT));
               h5::write(g.id(), "reach", std::vector<double>(model_->percepts.size(), -1.0));
             })),
             "reach");
}

// Version 4 added the voter's rules: a version 3 file without them loads with the paper's
// (count, no full information); a version 4 file without them is refused by name.
TEST_F(ModelTest, VoterRulesAndTheVersionBeforeThem) {
  ASSERT_TRUE(model_->voter.has_value());
  auto strip = [](hid_t r) {
    h5::Handle g(H5Gopen2(r, "classifiers/wm", H5P_DEFAULT));
    H5Adelete(g.id(), "vote_rule");
    H5Adelete(g.id(), "full_information");
  };
  const model::Model v3 = model::load_model(mutated("v3rules.h5", [&](hid_t r) {
    strip(r);
    h5::write_attr(r, "format_version", int64_t(3));
  }));
  ASSERT_TRUE(v3.voter.has_value());
  EXPECT_TRUE(v3.voter->rules() == wm::VoterRules{});
  EXPECT_HAS(load_error(mutated("v4bare.h5", strip)), "vote_rule");
  // The margin threshold (--wm-threshold cv): absent is 0; stored, it must be finite.
  EXPECT_EQ(model_->voter->rules().margin_threshold, 0.0);
  auto threshold = [&](double t) {
    return [t](hid_t r) {
      h5::Handle g(H5Gopen2(r, "classifiers/wm", H5P_DEFAULT));
      h5::write_attr(g.id(), "margin_threshold", t);
    };
  };
  EXPECT_EQ(model::load_model(mutated("thr.h5", threshold(-0.25))).voter->rules().margin_threshold, -0.25);
  EXPECT_HAS(load_error(mutated("thrnan.h5", threshold(std::nan("")))), "margin_threshold");
}

// A model that a version-5 reader would misread (it skips attributes it does not know) is
// written as version 6: the joint rule's mean over the frame, a keypoint pyramid other than
// cv::ORB's; any other model stays version 5, so older readers keep reading it.
TEST_F(ModelTest, WhatAnOlderReaderWouldMisreadIsVersion6) {
  auto version_of = [](const std::string& p) {
    h5::Handle f = h5::open_file(p);
    return h5::read_attr_int(f.id(), "format_version", p);
  };
  EXPECT_EQ(model::written_format_version(*model_), 5);
  EXPECT_EQ(version_of((dir_ / "good.h5").string()), 5);
  model::Model m = *model_;
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kJoint;
  rules.frame_mean = true;
  m.voter = wm::Voter(m.percept_names(), wm::Options{}, 1.0, {}, rules);
  EXPECT_EQ(model::written_format_version(m), 6);
  const std::string p = (dir_ / "frame_mean.h5").string();
  model::save_model(m, p);
  EXPECT_EQ(version_of(p), 6);
  const model::Model back = model::load_model(p);
  ASSERT_TRUE(back.voter.has_value());
  EXPECT_TRUE(back.voter->rules() == rules);
  rules.frame_mean = false;  // the mean over the chunks: an older reader reads it right
  m.voter = wm::Voter(m.percept_names(), wm::Options{}, 1.0, {}, rules);
  EXPECT_EQ(model::written_format_version(m), 5);
  features::FeatureParams kp;
  kp.units = "orb";
  m.params = kp;
  EXPECT_EQ(model::written_format_version(m), 5);  // cv::ORB's 8 x 1.2
  m.params.orb_levels = 16;
  EXPECT_EQ(model::written_format_version(m), 6);
  m.params.orb_levels = features::kDefaultOrbLevels;
  m.params.orb_scale = 1.1;
  EXPECT_EQ(model::written_format_version(m), 6);
  m.params.units = "windows";  // a window model has no pyramid: the fields are not written
  EXPECT_EQ(model::written_format_version(m), 5);
}

// Version 1 had no assignment attributes: such a file loads with no gate and every percept
// offered; a version 2 file without them, or with values out of range, is refused by name.
TEST_F(ModelTest, AssignmentAttributesAndTheVersionBeforeThem) {
  auto strip = [](hid_t r) {
    h5::Handle g(H5Gopen2(r, "percepts", H5P_DEFAULT));
    H5Adelete(g.id(), "gate_distance");
    H5Adelete(g.id(), "max_df");
    h5::Handle c(H5Gopen2(r, "classifiers", H5P_DEFAULT));
    H5Adelete(c.id(), "baseline_input");
  };
  const model::Model v1 = model::load_model(mutated("v1.h5", [&](hid_t r) {
    strip(r);
    h5::write_attr(r, "format_version", int64_t(1));
  }));
  EXPECT_TRUE(std::isinf(v1.assignment.gate_distance));
  EXPECT_EQ(v1.assignment.max_df, 1.0);
  EXPECT_EQ(v1.baseline_input, "presence");
  EXPECT_EQ(v1.labels, model_->labels);
  EXPECT_HAS(load_error(mutated("v2bare.h5", strip)), "gate_distance");
  auto set = [](const char* name, double v) {
    return [=](hid_t r) {
      h5::Handle g(H5Gopen2(r, "percepts", H5P_DEFAULT));
      h5::write_attr(g.id(), name, v);
    };
  };
  EXPECT_HAS(load_error(mutated("gate.h5", set("gate_distance", -1.0))), "gate_distance");
  EXPECT_HAS(load_error(mutated("gatenan.h5", set("gate_distance", std::nan("")))), "gate_distance");
  EXPECT_HAS(load_error(mutated("df0.h5", set("max_df", 0.0))), "max_df");
  EXPECT_HAS(load_error(mutated("df2.h5", set("max_df", 1.5))), "max_df");
  EXPECT_HAS(load_error(mutated("mp.h5", set("min_persistence", 1.5))), "min_persistence");
  EXPECT_HAS(load_error(mutated("mpneg.h5", set("min_persistence", -0.1))), "min_persistence");
  EXPECT_HAS(load_error(mutated("mpnan.h5", set("min_persistence", std::nan("")))), "min_persistence");
  // A file without min_persistence (every file before the option) offers every percept.
  const model::Model nomp = model::load_model(mutated("nomp.h5", [](hid_t r) {
    h5::Handle g(H5Gopen2(r, "percepts", H5P_DEFAULT));
    H5Adelete(g.id(), "min_persistence");
  }));
  EXPECT_EQ(nomp.assignment.min_persistence, 0.0);
  EXPECT_HAS(load_error(mutated("input.h5", [](hid_t r) {
               h5::Handle g(H5Gopen2(r, "classifiers", H5P_DEFAULT));
               h5::write_attr(g.id(), "baseline_input", std::string("counts"));
             })),
             "baseline_input");
  EXPECT_HAS(load_error(mutated("chunks.h5", [](hid_t r) {
               h5::Handle g(H5Gopen2(r, "classifiers", H5P_DEFAULT));
               h5::write_attr(g.id(), "chunks", std::string("segments"));
             })),
             "chunks");
  EXPECT_HAS(load_error(mutated("conn.h5", [](hid_t r) {
               h5::Handle g(H5Gopen2(r, "classifiers", H5P_DEFAULT));
               h5::write_attr(g.id(), "connectivity", int64_t(6));
             })),
             "connectivity");
  const model::Model inf = model::load_model(mutated("gateinf.h5", set("gate_distance", INFINITY)));
  EXPECT_TRUE(std::isinf(inf.assignment.gate_distance));
}

TEST_F(ModelTest, WrongShapesOrTypes) {
  const auto labels = read<int32_t>("database", "labels");
  EXPECT_HAS(load_error(mutated("short.h5", [&](hid_t r) {
               replace(r, "database", "labels", std::vector<int32_t>(labels.begin(), labels.end() - 1));
             })),
             "labels");
  EXPECT_HAS(load_error(mutated("type.h5", [&](hid_t r) {
               replace(r, "database", "texture", std::vector<int32_t>(model_->database->texture.size(), 0),
                       {model_->database->rows(), static_cast<hsize_t>(model_->database->texture_dims)});
             })),
             "texture: wrong type");
  // A dataset that declares far more values than the file stores (refused before allocating).
  EXPECT_HAS(load_error(mutated("sparse.h5", [&](hid_t r) {
               h5::Handle g(H5Gopen2(r, "database", H5P_DEFAULT));
               H5Ldelete(g.id(), "labels", H5P_DEFAULT);
               hsize_t n = model_->database->rows();
               h5::Handle space(H5Screate_simple(1, &n, nullptr));
               h5::Handle ds(H5Dcreate2(g.id(), "labels", H5T_NATIVE_INT32, space.id(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
             })),
             "labels: declares");
  EXPECT_HAS(load_error(mutated("rank.h5", [&](hid_t r) {
               replace(r, "database", "texture", model_->database->texture, {model_->database->texture.size()});
             })),
             "texture: rank 1");
  EXPECT_HAS(load_error(mutated("rows.h5", [](hid_t r) {
               h5::Handle g(H5Gopen2(r, "database", H5P_DEFAULT));
               h5::write_attr(g.id(), "rows", int64_t(1) << 40);
             })),
             "'rows'");
  EXPECT_HAS(load_error(mutated("indptr.h5", [&](hid_t r) {
               auto p = model_->database->hist_indptr;
               p[3] = p[2] - 1;  // decreasing
               replace(r, "database", "hist_indptr", p);
             })),
             "hist_indptr");
  EXPECT_HAS(load_error(mutated("bins.h5", [&](hid_t r) {
               auto ix = model_->database->hist_indices;
               ix[0] = 10000;  // bin out of range
               replace(r, "database", "hist_indices", ix);
             })),
             "hist_indices");
}

TEST_F(ModelTest, TreeIndicesOutOfRange) {
  const size_t rows = model_->database->rows();
  const auto& t = model_->tree;
  auto edit = [&](const char* name, auto vec, size_t i, auto value) {
    vec[i] = value;
    return mutated(std::string("tree_") + name + ".h5", [&](hid_t r) { replace(r, "tree", name, vec); });
  };
  EXPECT_HAS(load_error(edit("child_begin", t.child_begin, 0, int64_t(1000000))), ":/tree");
  EXPECT_HAS(load_error(edit("child_begin", t.child_begin, 0, int64_t(0))), ":/tree");  // a cycle to the root
  EXPECT_HAS(load_error(edit("child_count", t.child_count, 0, int32_t(-3))), ":/tree");
  size_t leaf = 0;
  while (t.child_count[leaf] != 0) ++leaf;
  EXPECT_HAS(load_error(edit("member_begin", t.member_begin, leaf, int64_t(rows * 3))), ":/tree");
  EXPECT_HAS(load_error(edit("member_count", t.member_count, leaf, int64_t(rows + 1))), ":/tree");
  EXPECT_HAS(load_error(edit("members", t.members, 0, int64_t(rows + 5))), ":/tree");
  EXPECT_HAS(load_error(edit("members", t.members, 0, t.members[1])), ":/tree");  // a row twice
  EXPECT_HAS(load_error(edit("centre", t.centre, 1, int64_t(-7))), ":/tree");
  EXPECT_HAS(load_error(edit("label", t.label, leaf, int32_t(77))), ":/tree");
}

TEST_F(ModelTest, PerceptIdsOutOfRange) {
  auto labels = model_->labels;
  labels[2] = 4;  // only 3 percepts
  EXPECT_HAS(load_error(mutated("label4.h5", [&](hid_t r) { replace(r, "database", "labels", labels); })),
             "percept id 4");
  labels[2] = -1;
  EXPECT_HAS(load_error(mutated("labelneg.h5", [&](hid_t r) { replace(r, "database", "labels", labels); })),
             "percept id -1");
  EXPECT_HAS(load_error(mutated("ids.h5", [&](hid_t r) { replace(r, "percepts", "id", std::vector<int32_t>{1, 3, 2}); })),
             ":id");
  EXPECT_HAS(load_error(mutated("exemplar.h5", [&](hid_t r) {
               replace(r, "percepts", "exemplar", std::vector<int64_t>{1, 2, int64_t(1) << 40});
             })),
             "exemplar");
  EXPECT_HAS(load_error(mutated("findptr.h5", [&](hid_t r) {
               replace(r, "percepts", "frames_indptr", std::vector<int64_t>{0, 4, 2, 6});
             })),
             "frames_indptr");
  // Ends right but jumps past the end in the middle (found by fuzz-model: an over-read).
  EXPECT_HAS(load_error(mutated("findptr2.h5", [&](hid_t r) {
               replace(r, "percepts", "frames_indptr", std::vector<int64_t>{0, int64_t(1) << 36, 3, 6});
             })),
             "frames_indptr");
  auto frame = model_->frame_of;
  frame[0] = 2;  // provenance lists 2 files
  EXPECT_HAS(load_error(mutated("frame.h5", [&](hid_t r) { replace(r, "database", "frame", frame); })),
             "provenance/files");
}

TEST_F(ModelTest, NanOrInfInTheDatabase) {
  const auto& db = *model_->database;
  for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                          -std::numeric_limits<float>::infinity()}) {
    auto tex = db.texture;
    tex[tex.size() / 2] = bad;
    const std::string e = load_error(mutated("nan.h5", [&](hid_t r) {
      replace(r, "database", "texture", tex, {db.rows(), static_cast<hsize_t>(db.texture_dims)});
    }));
    EXPECT_HAS(e, "texture");
  }
}

TEST_F(ModelTest, FeaturesFileRoundTripAndCorruption) {
  features::FeatureParams p;
  cv::Mat img(48, 64, CV_8UC3);
  cv::theRNG().state = 3;
  cv::randu(img, 0, 255);
  const features::FrameFeatures f = features::extract_scalar(img, p);
  const std::string path = (dir_ / "f.h5").string();
  features::write_features_file(path, f, "random.png");
  const features::FrameFeatures g = features::read_features_file(path);
  EXPECT_TRUE(g.params == f.params);
  EXPECT_EQ(g.grid.cols, f.grid.cols);
  EXPECT_EQ(g.grid.rows, f.grid.rows);
  EXPECT_EQ(g.set.hist_indptr, f.set.hist_indptr);
  EXPECT_EQ(g.set.hist_indices, f.set.hist_indices);
  EXPECT_EQ(g.set.hist_counts, f.set.hist_counts);
  EXPECT_EQ(g.set.texture, f.set.texture);

  auto corrupt = [&](const std::string& name, auto edit) {
    const std::string q = (dir_ / name).string();
    fs::copy_file(path, q, fs::copy_options::overwrite_existing);
    {
      h5::Handle file(H5Fopen(q.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
      edit(file.id());
    }
    try {
      features::read_features_file(q);
    } catch (const util::InputError& e) {
      return std::string(e.what());
    }
    ADD_FAILURE() << name << " loaded";
    return std::string();
  };
  auto rewrite = [](hid_t root, const char* name, const auto& data, std::vector<hsize_t> dims) {
    H5Ldelete(root, name, H5P_DEFAULT);
    h5::write(root, name, data, dims);
  };
  EXPECT_HAS(corrupt("f1.h5", [](hid_t r) { h5::write_attr(r, "format", std::string("wmscene-model")); }), "'format'");
  EXPECT_HAS(corrupt("f2.h5", [](hid_t r) { h5::write_attr(r, "grid_cols", int64_t(3)); }), "hist_indptr");
  EXPECT_HAS(corrupt("f3.h5", [](hid_t r) { h5::write_attr(r, "grid_rows", int64_t(-1)); }), "grid_");
  EXPECT_HAS(corrupt("f4.h5", [&](hid_t r) {
               std::vector<float> v(f.set.hist_counts.size(), 0.3f / 225.0f);  // not a count
               rewrite(r, "hist_values", v, {v.size()});
             }),
             "hist_values");
  EXPECT_HAS(corrupt("f5.h5", [&](hid_t r) {
               auto t = f.set.texture;
               t[0] = std::numeric_limits<float>::quiet_NaN();
               rewrite(r, "texture", t, {f.set.rows(), static_cast<hsize_t>(f.set.texture_dims)});
             }),
             "texture");
  EXPECT_HAS(corrupt("f6.h5", [&](hid_t r) { h5::write_attr(r, "gabor_set", int64_t(7)); }), "gabor_set");
  EXPECT_HAS(corrupt("f7.h5", [&](hid_t r) { h5::write_attr(r, "achromatic", int64_t(2)); }), "achromatic");
  {  // The achromatic option round-trips; a file written before it existed (no attribute) reads as off.
    features::FeatureParams pa;
    pa.achromatic = true;
    const std::string pa_path = (dir_ / "fa.h5").string();
    features::write_features_file(pa_path, features::extract_scalar(img, pa), "random.png");
    EXPECT_TRUE(features::read_features_file(pa_path).params.achromatic);
    {
      h5::Handle file(H5Fopen(pa_path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
      ASSERT_GE(H5Adelete(file.id(), "achromatic"), 0);
    }
    EXPECT_FALSE(features::read_features_file(pa_path).params.achromatic);
  }
  {  // The colour normalisation round-trips; absent reads as none; an unknown one is refused.
    features::FeatureParams pg;
    pg.colour_norm = "grey-world";
    const std::string pg_path = (dir_ / "fg.h5").string();
    features::write_features_file(pg_path, features::extract_scalar(img, pg), "random.png");
    EXPECT_EQ(features::read_features_file(pg_path).params.colour_norm, "grey-world");
    {
      h5::Handle file(H5Fopen(pg_path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
      ASSERT_GE(H5Adelete(file.id(), "colour_norm"), 0);
    }
    EXPECT_EQ(features::read_features_file(pg_path).params.colour_norm, "none");
  }
  EXPECT_HAS(corrupt("f8.h5", [&](hid_t r) { h5::write_attr(r, "colour_norm", std::string("retinex")); }),
             "colour_norm");
  std::ifstream in(path, std::ios::binary);
  const std::string bytes(std::istreambuf_iterator<char>(in), {});
  const std::string cut = (dir_ / "fcut.h5").string();
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(features::read_features_file(cut), util::InputError);
}

// The isolated loader (the child reads the HDF5 file, the parent decodes and validates the
// wire form) gives exactly what the in-process loader gives: every field, trained classifiers
// included.
TEST_F(ModelTest, IsolatedLoadKeepsEveryField) {
  model::Model rich = *model_;
  const auto names = rich.percept_names();
  for (uint64_t u = 1; u < 40; u += 3) {  // learned conjunctive weights (sparse in the file)
    auto& w = rich.voter->wm();
    w.set_weight(w.conj_offset() + u, 0.5 + 0.01 * static_cast<double>(u));
  }
  rich.voter->set_margin_threshold(0.0125);  // --wm-threshold cv
  rich.perceptron.emplace(names);
  rich.perceptron->train({1, 0, 1}, true);
  rich.perceptron->train({0, 1, 0}, false);
  rich.svm.emplace(names);
  rich.svm->train({{1, 0, 1}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}}, {true, false, true, false});
  rich.provenance.created = model::utc_now_iso8601();
  const std::string p = (dir_ / "rich.h5").string();
  model::save_model(rich, p);
  const model::Model in_process = model::load_model_in_process(p);
  const model::Model isolated = model::load_model(p);
  expect_same_model(in_process, isolated);
  expect_same_model(rich, isolated);
  EXPECT_EQ(model::model_to_wire(in_process), model::model_to_wire(isolated));
  expect_no_child_left();
}

// The files that crash or hang libhdf5 1.10.8 in process (found by fuzz-model and
// fuzz-features) end in an InputError naming the file, through both isolated loaders.
TEST_F(ModelTest, FilesThatCrashLibhdf5AreContained) {
  const fs::path dir = fs::path(WMSCENE_SOURCE_DIR) / "fuzz" / "hdf5-crashes";
  util::IsolateOptions o;
  o.timeout_s = 5;  // the hang takes far longer; the default is 30 s
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string p = e.path().string();
    ++files;
    for (int kind = 0; kind < 2; ++kind) {
      try {
        if (kind == 0)
          (void)model::load_model(p, o);
        else
          (void)features::read_features_file(p, o);
        ADD_FAILURE() << p << " loaded";
      } catch (const util::InputError& err) {
        EXPECT_HAS(err.what(), p);
      }
    }
  }
  EXPECT_EQ(files, 3u);
  expect_no_child_left();
}

// The parent's side of the trust boundary: a cut or bit-flipped wire buffer decodes to an
// InputError or to a model that passed validate_model, never to a crash or a bad model.
TEST_F(ModelTest, CorruptWireBuffersAreRefused) {
  const std::string good = model::model_to_wire(*model_);
  EXPECT_NO_THROW(model::model_from_wire(good, "m.h5"));
  for (size_t n = 0; n < good.size(); n += n < 256 ? 1 : good.size() / 97)
    EXPECT_THROW(model::model_from_wire(good.substr(0, n), "m.h5"), util::InputError) << n;
  EXPECT_THROW(model::model_from_wire(good + '\0', "m.h5"), util::InputError);
  util::Rng rng(11);
  size_t refused = 0;
  for (int i = 0; i < 400; ++i) {
    std::string bad = good;
    // Bits in the first 4 KiB (header, parameters, the database's counts and indices) and
    // anywhere.
    const size_t at = i % 2 == 0 ? rng.below(std::min<size_t>(4096, bad.size())) : rng.below(bad.size());
    bad[at] = static_cast<char>(bad[at] ^ (1 << rng.below(8)));
    try {
      const model::Model m = model::model_from_wire(bad, "m.h5");
      model::validate_model(m, "m.h5");  // what came through is valid
      (void)m.search_tree();
    } catch (const util::InputError& e) {
      EXPECT_HAS(e.what(), "m.h5");
      ++refused;
    }
  }
  EXPECT_GT(refused, 50u);
  // A features buffer is not a model, and the other way round.
  features::FeatureParams fp;
  cv::Mat img(40, 40, CV_8UC3, cv::Scalar(10, 200, 30));
  const std::string fw = features::features_to_wire(features::extract_scalar(img, fp));
  EXPECT_THROW(model::model_from_wire(fw, "m.h5"), util::InputError);
  EXPECT_THROW(features::features_from_wire(good, "f.h5"), util::InputError);
  EXPECT_NO_THROW(features::features_from_wire(fw, "f.h5"));
  for (size_t n = 0; n < fw.size(); n += 1 + n / 8)
    EXPECT_THROW(features::features_from_wire(fw.substr(0, n), "f.h5"), util::InputError) << n;
}

// validate_model is the one check of a model in memory: it catches what the HDF5 reader's
// shapes would have caught too, for a model that comes from anywhere.
TEST_F(ModelTest, ValidateModelChecksTheShapesAgainstEachOther) {
  auto error = [](const model::Model& m) {
    try {
      model::validate_model(m, "m.h5");
    } catch (const util::InputError& e) {
      return std::string(e.what());
    }
    return std::string("valid");
  };
  EXPECT_EQ(error(*model_), "valid");
  model::Model m = *model_;
  m.labels.pop_back();
  EXPECT_HAS(error(m), "m.h5:/database: labels or frame");
  m = *model_;
  auto db = std::make_shared<features::FeatureSet>(*m.database);
  db->hist_indptr[2] = static_cast<int64_t>(db->hist_indices.size()) + 100;  // past the end mid-way
  m.database = db;
  EXPECT_HAS(error(m), "hist_indptr");
  m = *model_;
  m.params.gabor_set = 2;  // T = 16, the database holds 40
  EXPECT_HAS(error(m), "differ from /features");
  m = *model_;
  m.tree_options.leaf_size = m.tree.leaf_size + 1;
  EXPECT_HAS(error(m), "m.h5:/tree");
  m = *model_;
  m.percepts[1].name = "";
  EXPECT_HAS(error(m), "m.h5:/percepts:name");
}

// A child that returns garbage instead of a model: the parent refuses it.
TEST_F(ModelTest, AChildReturningGarbageIsRefused) {
  const std::string p = (dir_ / "good.h5").string();
  const util::IsolatedResult r = util::run_isolated(p, [] { return std::string(1000, '\x5a'); });
  EXPECT_THROW(model::model_from_wire(r.bytes(), p), util::InputError);
  expect_no_child_left();
}

}  // namespace

// Persistence: the share of a percept's training frames whose neighbour frame (before or after)
// holds it too, hand-counted; offered() applies min_persistence beside max_df.
TEST(ModelPersistence, HandCountedAndAppliedToChunks) {
  model::Model m = small_model();
  m.provenance.files = {"0.jpg", "1.jpg", "2.jpg", "3.jpg", "4.jpg", "5.jpg", "6.jpg", "7.jpg"};
  m.assignment.max_df = 1.0;
  m.percepts[0].frames = {0, 2, 4};     // scattered: no neighbour
  m.percepts[1].frames = {0, 1, 5};     // a run of two and one alone: 2 of 3
  m.percepts[2].frames = {3, 4, 5, 6};  // one run
  EXPECT_DOUBLE_EQ(m.persistence(1), 0.0);
  EXPECT_DOUBLE_EQ(m.persistence(2), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.persistence(3), 1.0);
  EXPECT_DOUBLE_EQ(m.persistence(0), 0.0);
  EXPECT_THROW(m.persistence(4), util::InputError);
  m.assignment.min_persistence = 0.0;  // off: every percept
  EXPECT_TRUE(m.offered(1) && m.offered(2) && m.offered(3));
  m.assignment.min_persistence = 0.6;
  EXPECT_FALSE(m.offered(1));
  EXPECT_TRUE(m.offered(2));
  EXPECT_TRUE(m.offered(3));
  m.assignment.min_persistence = 0.7;
  EXPECT_FALSE(m.offered(2));
  EXPECT_TRUE(m.offered(3));
  m.assignment.max_df = 0.4;  // both rules: percept 3 is in half the frames
  EXPECT_FALSE(m.offered(3));
  m.percepts[2].frames.clear();
  m.assignment.max_df = 1.0;
  EXPECT_DOUBLE_EQ(m.persistence(3), 0.0);
  EXPECT_FALSE(m.offered(3));
  EXPECT_FALSE(m.offered(0));
}
