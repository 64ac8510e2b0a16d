// The evaluate command end to end on a small revisit set of the simulator (pass 1 -> pass 2):
// it runs, scores every scored frame, prints JSON with every key, writes the report; and bad
// input (a test pass without a scored frame, a target column missing from one pass, a label CSV
// naming a missing file) exits 2 naming the fault and writes nothing.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "eval/evaluate.hpp"
#include "eval/masks.hpp"
#include "io/labels.hpp"
#include "sim/presets.hpp"
#include "util/error.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

struct CmdResult {
  int code = -1;
  std::string out, err;
};

// Runs build/bin/evaluate with args; stdout and stderr captured separately.
CmdResult evaluate_cmd(const std::string& args, const fs::path& dir) {
  const char* bin = std::getenv("WMSCENE_BIN");
  const std::string exe = std::string(bin ? bin : WMSCENE_BINARY_DIR "/bin") + "/evaluate";
  if (!fs::exists(exe)) ADD_FAILURE() << exe << " does not exist (build the evaluate target)";
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = exe + " " + args + " > " + out.string() + " 2> " + err.string();
  const int status = std::system(cmd.c_str());
  CmdResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The comma-separated fields of a decisions.csv row whose file names hold no comma.
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
  return f;
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text;
  ASSERT_TRUE(out.good()) << p;
}

class Evaluate : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::path(WMSCENE_BINARY_DIR) / "test-data" / "evaluate";
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    sim::write_preset("revisit", (dir_ / "revisit").string(), 1, {240, 160});
    const io::LabelTable t = io::read_labels((dir_ / "revisit" / "pass2" / "labels.csv").string());
    for (const auto& c : t.columns)
      if (c != "margin") places_.push_back(c);
  }
  static std::string pass(int k) { return (dir_ / "revisit" / ("pass" + std::to_string(k))).string(); }
  static std::string targets() {
    std::string s;
    for (const auto& p : places_) s += (s.empty() ? "" : ",") + p;
    return s;
  }
  static std::string two_pass_args() {
    return "--train " + pass(1) + " --train-labels " + pass(1) + "/labels.csv --test " + pass(2) + " --test-labels " +
           pass(2) + "/labels.csv --target " + targets();
  }
  // evaluate trained on pass 1 and tested on the label CSV csv, writing its report to report.
  static CmdResult refused_run(const fs::path& csv, const fs::path& report) {
    return evaluate_cmd("--train-labels " + pass(1) + "/labels.csv --test-labels " + csv.string() + " --target " +
                            targets() + " --report " + report.string(),
                        dir_);
  }
  static fs::path dir_;
  static std::vector<std::string> places_;
};
fs::path Evaluate::dir_;
std::vector<std::string> Evaluate::places_;

}  // namespace

TEST(LandmarkPercept, TheLargestPresenceGapOnHandMadeImages) {
  // Three target images, three others. "door" is in every image, "sign" in the targets and one
  // other, "bin" in two targets and no other: gaps door 0, sign 2/3, bin 2/3 (tie: the first name).
  const std::vector<std::vector<std::string>> chunks{{"door", "sign", "bin"}, {"door", "sign", "sign"}, {"door", "sign", "bin"},
                                                     {"door"}, {"door", "sign"}, {"door", "wall"}};
  const std::vector<bool> target{true, true, true, false, false, false};
  double a = -1, b = -1;
  EXPECT_EQ(eval::landmark_percept(chunks, target, &a, &b), "bin");
  EXPECT_DOUBLE_EQ(a, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(b, 0.0);
  const std::vector<std::vector<std::string>> more{{"door", "sign"}, {"door", "sign"}, {"door", "sign", "bin"}, {"door"}, {"door"}, {"wall"}};
  EXPECT_EQ(eval::landmark_percept(more, target, &a, &b), "sign");  // gap 1 - 0
  EXPECT_DOUBLE_EQ(a, 1.0);
  EXPECT_EQ(eval::landmark_percept({{}, {}}, {true, false}), "");
  EXPECT_THROW(eval::landmark_percept({{}}, {true, false}), util::Error);
  eval::LandmarkPercept lm;
  lm.test_targets = 4, lm.test_targets_with = 3, lm.test_others = 10, lm.test_others_with = 2;
  EXPECT_TRUE(lm.meets_goal());
  lm.test_others_with = 3;
  EXPECT_FALSE(lm.meets_goal());
}

// decisions.csv quotes a field with a comma, a quote or a line break (RFC 4180) and writes a
// missing score as nan.
TEST(EvaluateReport, DecisionsCsvQuotesWhatNeedsIt) {
  eval::EvaluationResult r;
  r.scored_files = {"plain.jpg", "a,b \"c\".jpg"};
  eval::TargetResult t;
  t.column = "door";
  t.truth = {true, false};
  eval::MethodResult m;
  m.name = "svm";
  m.decisions = {true, true};
  m.values = {0.5, std::nan("")};
  t.classifiers.push_back(m);
  r.targets.push_back(t);
  EXPECT_EQ(eval::decisions_csv(r),
            "target,frame,file,truth,group,method,decision,score\n"
            "door,0,plain.jpg,1,classifier,svm,1,0.5\n"
            "door,1,\"a,b \"\"c\"\".jpg\",0,classifier,svm,1,nan\n");
}

TEST_F(Evaluate, TwoPassRunsScoresEveryFrameAndPrintsEveryKey) {
  ASSERT_GE(places_.size(), 2u) << "the revisit preset has two or more place columns";
  const fs::path report = dir_ / "report";
  const CmdResult r = evaluate_cmd(two_pass_args() + " --wm-sizes 1,2 --wm-seeds 2 --learn --json --report " + report.string(), dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const io::LabelTable t = io::read_labels(pass(2) + "/labels.csv");
  const auto margin = t.binary_column("margin");
  size_t scored = 0;
  for (int m : margin) scored += m == 0;
  EXPECT_EQ(j.at("scored_frames").get<size_t>(), scored);
  EXPECT_EQ(j.at("margin_frames").get<size_t>(), t.paths.size() - scored);
  EXPECT_EQ(j.at("protocol"), "two-pass");
  const double unassigned = j.at("unassigned").get<double>();
  EXPECT_GE(unassigned, 0.0);
  EXPECT_LE(unassigned, 1.0);
  EXPECT_GT(j.at("chunks_per_frame").at("median").get<double>(), 0.0);
  EXPECT_GT(j.at("ms_per_frame").at("total").get<double>(), 0.0);
  const std::vector<std::string> metrics{"balanced_accuracy", "precision", "recall", "f1", "pr_auc"};
  for (const auto& place : places_) {
    SCOPED_TRACE(place);
    const auto& tj = j.at("targets").at(place);
    EXPECT_EQ(tj.at("frames").get<size_t>(), scored);
    for (const char* group : {"classifiers", "learn"})
      for (const char* name : {"wm1", "wm2", "perceptron", "svm"}) {
        ASSERT_TRUE(tj.at(group).contains(name)) << group << " " << name;
        for (const auto& m : metrics) EXPECT_TRUE(tj.at(group).at(name).contains(m)) << group << " " << name << " " << m;
        const auto& c = tj.at(group).at(name).at("confusion");
        EXPECT_EQ(c.at("tp").get<size_t>() + c.at("fp").get<size_t>() + c.at("tn").get<size_t>() + c.at("fn").get<size_t>(),
                  scored);
      }
    for (const char* name : {"orb", "orb_bow", "hsv", "percepts_tfidf", "window_nn"}) {
      ASSERT_TRUE(tj.at("peers").contains(name)) << name;
      for (const auto& m : metrics) EXPECT_TRUE(tj.at("peers").at(name).contains(m)) << name << " " << m;
    }
    EXPECT_TRUE(tj.contains("unassigned"));
    const auto& lm = tj.at("landmark_percept");
    ASSERT_EQ(lm.at("percepts").size(), 1u) << "one split, one landmark percept";
    for (const char* k : {"train_target_presence", "train_other_presence", "test_target_presence", "test_other_presence"}) {
      EXPECT_GE(lm.at(k).get<double>(), 0.0) << k;
      EXPECT_LE(lm.at(k).get<double>(), 1.0) << k;
    }
    EXPECT_GE(lm.at("train_target_presence").get<double>(), lm.at("train_other_presence").get<double>())
        << "chosen for its gap on the training frames";
    EXPECT_EQ(lm.at("meets_goal").get<bool>(), lm.at("test_target_presence").get<double>() >= 0.75 &&
                                                    lm.at("test_other_presence").get<double>() <= 0.2);
    // Both classes are present in the scored frames, so balanced accuracy is defined.
    EXPECT_TRUE(tj.at("classifiers").at("svm").at("balanced_accuracy").is_number());
  }
  for (const char* f : {"report.md", "pr-curves.png", "decisions.png", "decisions.csv"}) EXPECT_TRUE(fs::exists(report / f)) << f;
  const std::string md = read_text(report / "report.md");
  EXPECT_NE(md.find("two-pass"), std::string::npos);
  {  // decisions.csv: a row per place, scored frame and method; its decisions give the JSON's confusions.
    std::istringstream csv(read_text(report / "decisions.csv"));
    std::string line;
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_EQ(line, "target,frame,file,truth,group,method,decision,score");
    std::map<std::string, std::array<size_t, 4>> confusion;  // "place group method": tp fp tn fn
    size_t rows = 0;
    while (std::getline(csv, line)) {
      const std::vector<std::string> f = csv_fields(line);
      ASSERT_EQ(f.size(), 8u) << line;  // these files' names hold no comma
      const bool truth = f[3] == "1", decision = f[6] == "1";
      auto& c = confusion[f[0] + " " + f[4] + " " + f[5]];
      ++c[truth ? (decision ? 0 : 3) : (decision ? 1 : 2)];
      ++rows;
    }
    size_t methods = 0;
    for (const auto& place : places_) {
      const auto& tj = j.at("targets").at(place);
      for (const auto& [group, key] : {std::pair<std::string, std::string>{"classifier", "classifiers"}, {"learn", "learn"}, {"peer", "peers"}})
        for (const auto& [name, m] : tj.at(key).items()) {
          ++methods;
          if (m.value("seeds", 1) > 1 || name.rfind("wm", 0) == 0) continue;  // the WM's JSON figures are over seeds
          const auto& c = m.at("confusion");
          EXPECT_EQ(confusion[place + " " + group + " " + name],
                    (std::array<size_t, 4>{c.at("tp").get<size_t>(), c.at("fp").get<size_t>(), c.at("tn").get<size_t>(),
                                           c.at("fn").get<size_t>()}))
              << place << " " << group << " " << name;
        }
    }
    EXPECT_EQ(rows, methods * scored);
  }
  // The revisit set has make-hallway's masks: the percepts are measured against them.
  EXPECT_TRUE(j.at("masks").is_object());
  EXPECT_NE(md.find("## Percepts against the masks"), std::string::npos);
  for (const auto& place : places_) EXPECT_NE(md.find("`" + place + "`"), std::string::npos) << place;
}

// Keypoint units through the whole evaluation: the settings say so (with the keypoint units'
// summed vote and the reliable mode's full information), every unit is a keypoint of the
// frame, and the SVM and the WM recognise each place of the second pass (measured 0.88-1.00
// and 0.81-1.00 on these 240x160 frames; docs/results/percepts.md fourteenth round and
// docs/results/wm-learning.md eighth round for the full-size sets).
// With no --units and no --wm-sizes: the defaults are keypoint units and one capacity, W = 1.
TEST_F(Evaluate, KeypointUnitsRecogniseEveryPlaceOfTheSecondPass) {
  const CmdResult r = evaluate_cmd(two_pass_args() + " --wm-seeds 1 --peers none --json", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NE(j.at("settings").get<std::string>().find("units=orb"), std::string::npos) << j.at("settings");
  EXPECT_NE(j.at("settings").get<std::string>().find("min cluster rows 4"), std::string::npos) << j.at("settings");
  EXPECT_NE(j.at("settings").get<std::string>().find("vote joint threshold cv least-squares TD ridge 20, seeds"), std::string::npos) << j.at("settings");
  EXPECT_GT(j.at("percepts").get<double>(), 10.0);
  const double unassigned = j.at("unassigned").get<double>();
  EXPECT_GT(unassigned, 0.0);  // the reach leaves the view-specific keypoints out
  EXPECT_LT(unassigned, 1.0);
  for (const auto& place : places_) {
    SCOPED_TRACE(place);
    const auto& c = j.at("targets").at(place).at("classifiers");
    EXPECT_GE(c.at("svm").at("balanced_accuracy").get<double>(), 0.8);
    // The joint rule with the smallest percept 8: 0.86 / 0.95 / 1.00 here (the summed vote with
    // full information 0.81 / 0.93 / 1.00, the SVM 0.92 / 0.88 / 1.00).
    EXPECT_GE(c.at("wm1").at("balanced_accuracy").get<double>(), 0.8);
    EXPECT_FALSE(c.contains("wm2")) << "keypoint units evaluate W = 1 unless --wm-sizes says otherwise";
  }
}

TEST_F(Evaluate, CrossValidationHoldsOutEveryScoredFrameOnce) {
  eval::EvaluateOptions o;
  o.leave_one_out = true;
  o.folds = 5;  // interleaved folds: leave-one-out with fewer models, same code path
  o.labels = pass(1) + "/labels.csv";
  o.targets = {places_.front()};
  o.wm_sizes = {1};
  o.wm_seeds = 1;
  o.peers = {"orb", "percepts_tfidf"};
  o.build.device = "scalar";
  const eval::EvaluationResult r = eval::evaluate(o);
  const io::LabelTable t = io::read_labels(o.labels);
  const auto margin = t.binary_column("margin");
  size_t scored = 0, fold0 = 0;
  for (int m : margin) {
    if (m == 0 && scored % 5 == 0) ++fold0;
    scored += m == 0;
  }
  EXPECT_EQ(r.scored_files.size(), scored);
  EXPECT_EQ(r.models, 5u);  // one model per fold
  EXPECT_EQ(r.protocol, "5-fold cross-validation (interleaved)");
  ASSERT_EQ(r.targets.size(), 1u);
  EXPECT_EQ(r.targets[0].truth.size(), scored);
  EXPECT_EQ(r.targets[0].classifiers.size(), 3u);  // wm1, perceptron, svm
  EXPECT_EQ(r.targets[0].peers.size(), 2u);
  // The first fold's percepts are learned from every frame but its held-out ones.
  EXPECT_EQ(r.percept_frames, t.paths.size() - fold0);
  // ORB retrieves neighbouring frames of the same pass: far above chance.
  EXPECT_GT(r.targets[0].peers[0].scores.balanced_accuracy, 0.7);
}

TEST_F(Evaluate, TestPassWithoutScoredFrameIsRefused) {
  const fs::path csv = dir_ / "empty-labels.csv";
  {
    // Every row a margin row: nothing to score.
    const io::LabelTable t = io::read_labels(pass(2) + "/labels.csv");
    std::string text = "file";
    for (const auto& c : t.columns) text += "," + c;
    text += "\n";
    for (size_t r = 0; r < 3; ++r) {
      text += fs::relative(t.paths[r], dir_).string();
      for (const auto& c : t.columns) text += c == "margin" ? ",1" : ",0";
      text += "\n";
    }
    write_text(csv, text);
  }
  const fs::path report = dir_ / "report-empty";
  const CmdResult r = refused_run(csv, report);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(csv.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no scored frame"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(report));
  EXPECT_TRUE(r.out.empty());
}

TEST_F(Evaluate, TargetColumnMissingFromOnePassIsRefused) {
  const fs::path csv = dir_ / "pass2-one-column.csv";
  {
    const io::LabelTable t = io::read_labels(pass(2) + "/labels.csv");
    const int keep = t.column_index(places_.front());
    std::string text = "file," + places_.front() + "\n";
    for (size_t r = 0; r < t.paths.size(); ++r)
      text += fs::relative(t.paths[r], dir_).string() + "," + t.cells[r][size_t(keep)] + "\n";
    write_text(csv, text);
  }
  const fs::path report = dir_ / "report-column";
  const CmdResult r = refused_run(csv, report);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find(csv.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'" + places_[1] + "'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(report));
}

TEST_F(Evaluate, LabelCsvNamingAMissingFileIsRefused) {
  const fs::path csv = dir_ / "missing-file.csv";
  {
    std::string text = "file";
    for (const auto& p : places_) text += "," + p;
    text += "\nrevisit/pass2/no_such_frame.jpg";
    for (size_t i = 0; i < places_.size(); ++i) text += ",0";
    text += "\n";
    write_text(csv, text);
  }
  const fs::path report = dir_ / "report-missing";
  const CmdResult r = refused_run(csv, report);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("no_such_frame.jpg"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(report));
}

TEST_F(Evaluate, BadOptionsAreRefusedNamingTheOption) {
  CmdResult r = evaluate_cmd(two_pass_args() + " --wm-sizes 1,x", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--wm-sizes"), std::string::npos) << r.err;
  r = evaluate_cmd(two_pass_args() + " --peers orb,nope", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--peers"), std::string::npos) << r.err;
  r = evaluate_cmd(two_pass_args() + " --wm-test-prior maybe", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--wm-test-prior"), std::string::npos) << r.err;
  r = evaluate_cmd(two_pass_args() + " --wm-mode faithful --wm-test-prior 0.5", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--wm-test-prior"), std::string::npos) << r.err;
  r = evaluate_cmd(two_pass_args() + " --learn --online-perceptron weighted", dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--online-perceptron"), std::string::npos) << r.err;
  r = evaluate_cmd("--leave-one-out --target " + places_.front(), dir_);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--labels"), std::string::npos) << r.err;
}

// --online-perceptron: only the learning perceptron's steps differ. The places are rare in the
// training pass, so the balanced steps (the default) give it other scores than plain ones; every
// frozen score and the other learning classifiers' are the same.
TEST_F(Evaluate, OnlinePerceptronStepsChangeOnlyTheLearningPerceptron) {
  std::map<std::string, std::map<std::string, std::string>> rows;  // option -> "group,method,target,frame" -> score
  for (const std::string opt : {"balanced", "plain"}) {
    const fs::path report = dir_ / ("online-" + opt);
    const CmdResult r = evaluate_cmd(two_pass_args() + " --wm-sizes 1 --wm-seeds 1 --peers none --learn --online-perceptron " +
                                         opt + " --report " + report.string(),
                                     dir_);
    ASSERT_EQ(r.code, 0) << r.err;
    std::istringstream csv(read_text(report / "decisions.csv"));
    std::string line;
    std::getline(csv, line);  // header: target,frame,file,truth,group,method,decision,score
    while (std::getline(csv, line)) {
      const std::vector<std::string> f = csv_fields(line);
      ASSERT_EQ(f.size(), 8u) << line;  // these files' names hold no comma
      rows[opt][f[4] + "," + f[5] + "," + f[0] + "," + f[1]] = f[7];
    }
  }
  ASSERT_EQ(rows["balanced"].size(), rows["plain"].size());
  size_t differ = 0, learning_perceptron = 0;
  for (const auto& [key, score] : rows["balanced"]) {
    ASSERT_TRUE(rows["plain"].count(key)) << key;
    if (key.rfind("learn,perceptron,", 0) == 0) {
      ++learning_perceptron;
      differ += score != rows["plain"][key];
    } else {
      EXPECT_EQ(score, rows["plain"][key]) << key;
    }
  }
  EXPECT_GT(learning_perceptron, 0u);
  EXPECT_GT(differ, 0u) << "balanced steps left every learning perceptron score as the plain ones";
}

// The percepts against make-hallway's masks (--masks, default auto): measured on every scored
// unit, with shares in [0, 1] and one row per class present; an instrument: with --masks off the
// object is null and every classifier's score is the same.
TEST_F(Evaluate, MasksMeasureThePerceptsAndChangeNoScore) {
  const std::string args = two_pass_args() + " --wm-seeds 1 --peers none --json";
  const CmdResult r = evaluate_cmd(args, dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.contains("masks"));
  ASSERT_TRUE(j.at("masks").is_object()) << j.at("masks");
  const auto& m = j.at("masks");
  const size_t units = m.at("units").get<size_t>();
  EXPECT_GT(units, j.at("scored_frames").get<size_t>()) << "many keypoints a frame";
  // The same units as the run's unassigned share: every keypoint of every scored frame.
  EXPECT_DOUBLE_EQ(m.at("unassigned").get<double>(), j.at("unassigned").get<double>());
  size_t class_units = 0;
  ASSERT_GE(m.at("classes").size(), 3u) << m;
  for (const auto& [name, c] : m.at("classes").items()) {
    SCOPED_TRACE(name);
    EXPECT_EQ(eval::mask_class_name(c.at("id").get<int>()), name);
    EXPECT_GT(c.at("units").get<size_t>(), 0u) << "only the classes present";
    class_units += c.at("units").get<size_t>();
    for (const double v : {c.at("unassigned").get<double>(), c.at("pure_coverage").get<double>(),
                           c.at("best").at("purity").get<double>(), c.at("best").at("coverage").get<double>()}) {
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
    }
    EXPECT_EQ(c.at("best").at("pure").get<bool>(), c.at("best").at("purity").get<double>() >= eval::kPurePercept)
        << "one model: pure is the purity's";
  }
  EXPECT_EQ(class_units, units);
  EXPECT_TRUE(m.at("classes").contains("WoodPanel"));
  const auto& g = m.at("goals");
  EXPECT_EQ(g.at("unassigned_at_most_20pct").get<bool>(), m.at("unassigned").get<double>() <= 0.2);
  for (const char* k : {"pure_coverage_at_least_70pct", "BlackStripe_pure_percept_50pct",
                        "GreenBall_pure_percept_50pct", "LightWindow_pure_percept_50pct", "all"})
    EXPECT_TRUE(g.at(k).is_boolean()) << k;

  // --masks off: not measured, and not one score differs.
  const CmdResult off = evaluate_cmd(args + " --masks off", dir_);
  ASSERT_EQ(off.code, 0) << off.err;
  const auto k = nlohmann::json::parse(off.out);
  EXPECT_TRUE(!k.contains("masks") || k.at("masks").is_null()) << k.at("masks");
  EXPECT_EQ(k.at("targets"), j.at("targets"));
  EXPECT_EQ(k.at("unassigned"), j.at("unassigned"));
  EXPECT_EQ(k.at("percepts"), j.at("percepts"));

  // Window units: every window of the grid is a unit (240 x 160, N 15, M 10: 23 x 15 a frame).
  const CmdResult w = evaluate_cmd(two_pass_args() + " --units windows --wm-sizes 1 --wm-seeds 1 --peers none --json", dir_);
  ASSERT_EQ(w.code, 0) << w.err;
  const auto wj = nlohmann::json::parse(w.out);
  ASSERT_TRUE(wj.at("masks").is_object());
  EXPECT_EQ(wj.at("masks").at("units").get<size_t>(), wj.at("scored_frames").get<size_t>() * 23 * 15);
  EXPECT_DOUBLE_EQ(wj.at("masks").at("unassigned").get<double>(), wj.at("unassigned").get<double>());
}

// A scored frame without its mask: --masks on refuses the run naming the mask file; auto says
// so in a note and measures nothing.
TEST_F(Evaluate, AMissingMaskIsRefusedWithOnAndNotedWithAuto) {
  const fs::path copy = dir_ / "pass2-one-mask-less";
  fs::remove_all(copy);
  fs::copy(pass(2), copy, fs::copy_options::recursive);
  const io::LabelTable t = io::read_labels((copy / "labels.csv").string());
  const auto margin = t.binary_column("margin");
  size_t first_scored = 0;
  while (margin[first_scored]) ++first_scored;
  const fs::path gone = eval::mask_path(t.paths[first_scored]);
  ASSERT_TRUE(fs::remove(gone)) << gone;
  const std::string args = "--train-labels " + pass(1) + "/labels.csv --test-labels " + (copy / "labels.csv").string() +
                           " --target " + targets() + " --wm-seeds 1 --peers none --json";
  const CmdResult on = evaluate_cmd(args + " --masks on", dir_);
  EXPECT_EQ(on.code, 2) << on.err;
  EXPECT_NE(on.err.find(gone.filename().string()), std::string::npos) << on.err;
  EXPECT_NE(on.err.find("--masks"), std::string::npos) << on.err;
  EXPECT_TRUE(on.out.empty());

  const CmdResult aut = evaluate_cmd(args, dir_);
  ASSERT_EQ(aut.code, 0) << aut.err;
  const auto j = nlohmann::json::parse(aut.out);
  EXPECT_TRUE(!j.contains("masks") || j.at("masks").is_null());
  bool noted = false;
  for (const auto& n : j.at("notes"))
    noted = noted || (n.get<std::string>().find("1 of " + std::to_string(j.at("scored_frames").get<size_t>())) !=
                          std::string::npos &&
                      n.get<std::string>().find(gone.filename().string()) != std::string::npos);
  EXPECT_TRUE(noted) << j.at("notes");

  // A mask of another size than its frame is refused in every mode but off.
  cv::imwrite(gone.string(), cv::Mat(10, 10, CV_8UC1, cv::Scalar(4)));
  const CmdResult bad = evaluate_cmd(args, dir_);
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_NE(bad.err.find(gone.filename().string()), std::string::npos) << bad.err;
  EXPECT_EQ(evaluate_cmd(args + " --masks off", dir_).code, 0);
}
