// libFuzzer target: the trust boundary of the isolated loaders. The parent decodes and
// validates whatever bytes the child sent (model_from_wire, features_from_wire), in this
// process with full coverage; a child taken over by a hostile file can send anything.
// A model that passes is then run on one small frame (run_one_frame).
// Seeds: the wire form of the model and features seed files, made by this binary itself:
//   WMSCENE_WIRE_SEEDS="IN_DIR OUT_DIR" fuzz-wire    (loads each IN_DIR/*.h5 in process,
//   writes OUT_DIR/<name>.wire and exits; scripts/fuzz does this once)
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <algorithm>

#include <opencv2/core.hpp>

#include "features/distance.hpp"
#include "features/features_file.hpp"
#include "model/model.hpp"
#include "pipeline/runtime.hpp"
#include "util/error.hpp"

namespace {

// A model that passed validation must take a frame: the runtime's whole path (features on the
// scalar device, window labels, chunks, the WM's vote, the baselines) on a small random frame.
// Any error there is a check validate_model lacks.
void run_one_frame(const wmscene::model::Model& m) {
  const int side = std::max(32, 2 * m.params.window);
  if (side > 256) return;  // legal, but too slow for a fuzzer's step
  cv::Mat frame(side, side, CV_8UC3);
  cv::RNG rng(1);
  rng.fill(frame, cv::RNG::UNIFORM, 0, 256);
  wmscene::pipeline::RuntimeOptions o;
  o.perceive.device = "scalar";
  o.perceive.threads = 1;
  try {
    wmscene::pipeline::Runtime rt(m, o);
    (void)rt.to_json(rt.process(frame, "fuzz"));
  } catch (const wmscene::util::Error& e) {
    std::fprintf(stderr, "a valid model failed on its first frame: %s\n", e.what());
    std::abort();
  }
}

void make_seeds(const std::string& spec) {
  std::istringstream in(spec);
  std::string from, to;
  in >> from >> to;
  namespace fs = std::filesystem;
  fs::create_directories(to);
  int n = 0;
  for (const auto& e : fs::directory_iterator(from)) {
    const std::string p = e.path().string();
    std::string bytes;
    try {
      bytes = wmscene::model::model_to_wire(wmscene::model::load_model_in_process(p));
    } catch (const wmscene::util::Error&) {
      bytes = wmscene::features::features_to_wire(wmscene::features::read_features_file_in_process(p));
    }
    std::ofstream(fs::path(to) / (e.path().stem().string() + ".wire"), std::ios::binary) << bytes;
    ++n;
  }
  std::fprintf(stderr, "fuzz-wire: %d seeds in %s\n", n, to.c_str());
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* spec = std::getenv("WMSCENE_WIRE_SEEDS")) {
    make_seeds(spec);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const wmscene::model::Model m = wmscene::model::model_from_wire(bytes, "fuzz.h5");
    // What passed validation must be usable (the tree, the names) and must pass again when
    // sent again (the encoding of the classifiers is not canonical: compared by decoding).
    (void)m.search_tree();
    for (const int label : m.labels) (void)m.percept_name(label);
    run_one_frame(m);
    try {
      (void)wmscene::model::model_from_wire(wmscene::model::model_to_wire(m), "again.h5");
    } catch (const wmscene::util::Error& e) {
      std::fprintf(stderr, "a valid model did not pass again: %s\n", e.what());
      std::abort();
    }
  } catch (const wmscene::util::Error&) {
  }
  try {
    const wmscene::features::FrameFeatures f = wmscene::features::features_from_wire(bytes, "fuzz.h5");
    if (f.set.rows() != static_cast<size_t>(f.grid.count())) std::abort();
    if (f.set.rows() > 1) (void)wmscene::features::distance(f.set, 0, f.set, f.set.rows() - 1);
    if (wmscene::features::features_to_wire(f) != bytes) std::abort();
  } catch (const wmscene::util::Error&) {
  }
  return 0;
}
