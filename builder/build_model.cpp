// build-model: binds the command line onto pipeline::BuildOptions and calls the library.
//   build-model --images DIR|MANIFEST.csv --out MODEL.h5 [options]
//   build-model features --image IMG --out FEATURES.h5 [--device D]
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <iostream>
#include <optional>

#include "pipeline/cli_options.hpp"
#include "features/extract.hpp"
#include "features/features_file.hpp"
#include "io/image.hpp"
#include "pipeline/builder.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

using namespace wmscene;

int main(int argc, char** argv) {
  return util::run_main("build-model", [&]() -> int {
    util::install_stop_handlers();
    CLI::App app{"Learns the percepts of a training image set and writes an HDF5 model"};
    app.require_subcommand(0, 1);
    pipeline::BuildOptions o;
    std::string cut = "condensed", on_bad = "fail", log_level = "info";
    app.add_option("--images", o.images, "training images: a folder or a manifest CSV");
    app.add_option("--keyframes", o.keyframes,
                   "which training images learn the percepts: all, every:K (every K-th) or change:T (a frame whose "
                   "grey thumbnail differs from the last kept one's by a mean of >= T of the grey range)");
    app.add_option("--out", o.out, "the model file to write (HDF5)");
    pipeline::add_percept_options(app, o, cut);
    app.add_option("--preview", o.preview_dir, "write each training image beside its segmentation here (PNG)");
    app.add_option("--names", o.names_csv, "CSV of 'percept_NN,new_name' lines renaming percepts (before the classifiers)");
    app.add_option("--on-bad-image", on_bad, "skip or fail (default) on an unreadable image");
    app.add_option("--labels", o.classifiers.labels_csv, "label CSV: train the WM and baselines on these images");
    app.add_option("--target", o.classifiers.target_column, "the label column of --labels");
    app.add_option("--wm-size", o.classifiers.wm_size, "working memory capacity W (1..6)");
    pipeline::add_classifier_options(app, o.classifiers);
    app.add_option("--log-level", log_level, "quiet, info or debug");

    CLI::App* feat = app.add_subcommand("features", "write the features of one image (features HDF5 file)");
    std::string image, fout, fdevice = "auto";
    features::FeatureParams fp;
    feat->add_option("--image", image, "the image")->required();
    feat->add_option("--out", fout, "the features file to write")->required();
    feat->add_option("--device", fdevice, "auto|opencl|opencl:N|scalar");
    pipeline::add_feature_options(*feat, fp);
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "build-model", rc)) return rc;
    util::set_log_level(log_level);
    o.on_bad_image = io::parse_on_bad_image(on_bad);

    if (feat->parsed()) {
      features::Extractor ex(fp, features::DeviceSpec::parse(fdevice));
      const cv::Mat img = io::load_image(image);
      util::Stopwatch clock;
      const auto f = ex.extract(img, image);
      const double ms = clock.ms();
      features::write_features_file(fout, f, image);
      size_t nnz = f.set.hist_indices.size();
      std::printf("%s: %dx%d, %d x %d = %d windows (%s), %zu colour non-zeros (%.1f a window), %d texture values a window; %.1f ms on %s -> %s\n",
                  image.c_str(), img.cols, img.rows, f.grid.cols, f.grid.rows, f.grid.count(), fp.describe().c_str(), nnz,
                  double(nnz) / f.grid.count(), f.set.texture_dims, ms, ex.device_name().c_str(), fout.c_str());
      return 0;
    }
    pipeline::apply_cut(o, cut);
    if (o.images.empty()) throw util::InputError("--images: required (a folder or a manifest CSV)");
    if (o.out.empty()) throw util::InputError("--out: required (the model file)");
    pipeline::BuildReport report;
    std::optional<model::Model> built;
    try {
      built.emplace(pipeline::build_model(o, &report));
    } catch (const util::Error& e) {
      if (!util::stop_requested()) throw;
      std::fprintf(stderr, "build-model: %s\n", e.what());  // "interrupted; no model was written"
      return util::stop_exit_code();
    }
    const model::Model& m = *built;
    std::printf("%s", report.summary().c_str());
    std::printf("percepts: %zu\n", m.percepts.size());
    for (const auto& p : m.percepts)
      std::printf("  %-12s size %6lld  frames %3zu  colour BGR (%d, %d, %d)\n", p.name.c_str(), static_cast<long long>(p.size),
                  p.frames.size(), p.bgr[0], p.bgr[1], p.bgr[2]);
    if (m.voter) std::printf("classifiers trained on column '%s' (WM size %d)\n", m.target_column.c_str(), m.voter->wm().options().capacity);
    std::printf("model written to %s\n", o.out.c_str());
    return 0;
  });
}
