// build-model: binds the command line onto pipeline::BuildOptions and calls the library.
//   build-model --images DIR|MANIFEST.csv --out MODEL.h5 [options]
//   build-model features --image IMG --out FEATURES.h5 [--device D]
// Built with WMSCENE_MPI and started by mpiexec with several ranks, the ranks split the features
// stage through --features-cache, then the approximate tree's kNN graph (--mst approx|auto),
// and rank 0 builds the model (docs/scale.md).
#include <CLI/CLI.hpp>
#ifdef WMSCENE_HAVE_MPI
#include <mpi.h>
#endif

#include "util/cli.hpp"
#include <array>
#include <climits>
#include <cstdlib>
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

namespace {

#ifdef WMSCENE_HAVE_MPI
// MPI for the life of main when mpiexec started this process (its environment says so): MPI_Init,
// the rank and size, MPI_Finalize on every way out. Started otherwise, build-model does not
// touch MPI at all (no singleton start, no MPI signal handlers): one process, as without MPI.
struct Mpi {
  int rank = 0, size = 1;
  bool active = false;
  percepts::KnnShare share;  // the ranks' split of the approximate tree's kNN graph
  Mpi(int* argc, char*** argv) {
    active = std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
    if (!active) return;
    MPI_Init(argc, argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
  }
  ~Mpi() { finalize(); }
  // Done with MPI: finalizing as soon as the ranks need each other no more lets the others end
  // at once instead of polling a core while rank 0 builds.
  void finalize() {
    if (active) MPI_Finalize();
    active = false;
  }
  // Every rank's share of the features into the cache; true on the ranks that go on to
  // build_model once all shares are written: rank 0, and with --mst approx or auto every rank
  // (o.knn_share set: the others compute their share of the kNN graph and stop). A rank that
  // fails stops them all: its error on its own stderr, "another rank failed" on the others'.
  bool features(pipeline::BuildOptions& o) {
    if (size == 1) return true;
    if (o.features_cache.empty())
      throw util::InputError("--features-cache: required with " + std::to_string(size) +
                             " MPI ranks (they share the features through it: a folder every rank can see)");
    int ok = 1;
    std::string error;
    try {
      util::Stopwatch clock;
      const size_t n = pipeline::cache_feature_share(o, rank, size);
      util::log().info("rank {} of {}: {} frames extracted into {} in {:.2f} s", rank, size, n, o.features_cache,
                       clock.seconds());
    } catch (const std::exception& e) {
      ok = 0;
      error = e.what();
    }
    int all = 0;
    MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    if (!ok || !all || o.mst == "exact") finalize();
    if (!ok) throw util::Error("rank " + std::to_string(rank) + ": " + error);
    if (!all) throw util::Error("rank " + std::to_string(rank) + ": another rank failed in the features stage");
    if (o.mst == "exact") return rank == 0;
    share.part = rank;
    share.parts = size;
    share.exchange = [this](std::vector<uint32_t>& nbr, std::vector<double>& dist, std::vector<uint8_t>& fresh, int k,
                            std::array<uint64_t, 2>& sums) { exchange(nbr, dist, fresh, k, sums); };
    share.release = [this] { finalize(); };
    o.knn_share = &share;
    if (rank > 0) util::set_log_level("quiet");  // rank 0 tells the build; a helper's warnings and errors still show
    return true;
  }
  // KnnShare::exchange: every rank's block of rows gathered into every rank's lists (in place),
  // and the counts summed. The counts and displacements are in rows of k entries (a contiguous
  // datatype a row), so the gather holds up to INT_MAX rows rather than INT_MAX entries.
  void exchange(std::vector<uint32_t>& nbr, std::vector<double>& dist, std::vector<uint8_t>& fresh, int k,
                std::array<uint64_t, 2>& sums) const {
    const size_t n = nbr.size() / static_cast<size_t>(k);
    if (n > static_cast<size_t>(INT_MAX))
      throw util::Error("MPI: the kNN graph has " + std::to_string(n) + " rows, more than an MPI count holds (" +
                        std::to_string(INT_MAX) + ")");
    std::vector<int> counts(static_cast<size_t>(size)), displs(static_cast<size_t>(size));
    for (int p = 0; p < size; ++p) {
      const auto [first, last] = percepts::share_rows(n, p, size);
      counts[static_cast<size_t>(p)] = static_cast<int>(last - first);
      displs[static_cast<size_t>(p)] = static_cast<int>(first);
    }
    auto gather = [&](void* data, MPI_Datatype entry) {
      MPI_Datatype row;
      MPI_Type_contiguous(k, entry, &row);
      MPI_Type_commit(&row);
      MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data, counts.data(), displs.data(), row, MPI_COMM_WORLD);
      MPI_Type_free(&row);
    };
    gather(nbr.data(), MPI_UINT32_T);
    gather(dist.data(), MPI_DOUBLE);
    gather(fresh.data(), MPI_UINT8_T);
    MPI_Allreduce(MPI_IN_PLACE, sums.data(), 2, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
  }
  bool helper() const { return share.part > 0; }
  // A failure while the ranks still need each other: the others would wait in the next
  // exchange for this rank, so the whole run ends (the error is on this rank's stderr).
  void fail(const char* what) {
    if (!active || share.parts == 1) return;
    std::fprintf(stderr, "build-model: rank %d of %d: %s; ending every rank\n", rank, size, what);
    MPI_Abort(MPI_COMM_WORLD, util::stop_requested() ? util::stop_exit_code() : 1);
  }
};
#else
struct Mpi {
  Mpi(int*, char***) {}
  bool features(const pipeline::BuildOptions&) { return true; }
  bool helper() const { return false; }
  void fail(const char*) {}
};
#endif

}  // namespace

int main(int argc, char** argv) {
  Mpi mpi(&argc, &argv);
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
    app.add_option("--wm-size", o.classifiers.wm_size, "working memory capacity W (1..6; default 1, docs/wm.md; 2 or 3 for places told by a conjunction)");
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
    pipeline::finish_percept_options(app, o, cut);
    if (o.images.empty()) throw util::InputError("--images: required (a folder or a manifest CSV)");
    if (o.out.empty()) throw util::InputError("--out: required (the model file)");
    pipeline::BuildReport report;
    std::optional<model::Model> built;
    try {
      try {
        if (!mpi.features(o)) return 0;  // an MPI rank other than 0: its share is written
        built.emplace(pipeline::build_model(o, &report));
      } catch (const std::exception& e) {
        mpi.fail(e.what());
        throw;
      }
    } catch (const util::Error& e) {
      if (!util::stop_requested()) throw;
      std::fprintf(stderr, "build-model: %s\n", e.what());  // "interrupted; no model was written"
      return util::stop_exit_code();
    }
    if (mpi.helper()) return 0;  // an MPI rank other than 0: its share of the kNN graph is done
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
