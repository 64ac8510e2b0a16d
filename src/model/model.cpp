#include "model/model.hpp"

#include <algorithm>
#include <limits>
#include <cmath>
#include <unordered_map>
#include <ctime>

#include "features/features_file.hpp"
#include "features/keypoints.hpp"
#include "model/persist.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/h5.hpp"
#include "util/wire.hpp"

namespace wmscene::model {

namespace h5 = util::h5;
using util::InputError;

std::string utc_now_iso8601() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

const std::string& Model::percept_name(int label) const {
  static const std::string unassigned = "unassigned";
  if (label == 0) return unassigned;
  if (label < 0 || label > static_cast<int>(percepts.size()))
    throw InputError("percept label " + std::to_string(label) + " is out of range");
  return percepts[static_cast<size_t>(label) - 1].name;
}

std::vector<std::string> Model::percept_names() const {
  std::vector<std::string> n;
  for (const auto& p : percepts) n.push_back(p.name);
  return n;
}

double Model::document_frequency(int label) const {
  percept_name(label);  // range check
  if (label == 0 || provenance.files.empty()) return 0.0;
  return double(percepts[static_cast<size_t>(label) - 1].frames.size()) / double(provenance.files.size());
}

std::vector<double> Model::idf_weights() const {
  std::vector<double> w;
  const double n = double(std::max<size_t>(1, provenance.files.size()));
  for (const auto& p : percepts) w.push_back(std::log(n / double(std::max<size_t>(1, p.frames.size()))));
  return w;
}

std::vector<double> Model::idf_weights(const std::vector<std::string>& names) const {
  const std::vector<double> all = idf_weights();
  std::unordered_map<std::string, size_t> index;  // name -> first row (keypoint models: ~1000 percepts)
  index.reserve(percepts.size());
  for (size_t i = 0; i < percepts.size(); ++i) index.emplace(percepts[i].name, i);
  std::vector<double> w;
  w.reserve(names.size());
  for (const auto& n : names) {
    const auto it = index.find(n);
    if (it == index.end()) throw InputError("idf weights: percept '" + n + "' is not in the percept table");
    w.push_back(all[it->second]);
  }
  return w;
}

double Model::persistence(int label) const {
  percept_name(label);  // range check
  if (label == 0) return 0.0;
  const auto& f = percepts[static_cast<size_t>(label) - 1].frames;  // distinct, ascending
  if (f.empty()) return 0.0;
  size_t near = 0;
  for (size_t i = 0; i < f.size(); ++i)
    near += (i > 0 && f[i - 1] == f[i] - 1) || (i + 1 < f.size() && f[i + 1] == f[i] + 1);
  return double(near) / double(f.size());
}

bool Model::offered(int label) const {
  return label > 0 && document_frequency(label) <= assignment.max_df &&
         (assignment.min_persistence <= 0.0 || persistence(label) >= assignment.min_persistence);
}

size_t Model::database_rows() const {
  if (params.keypoint_units()) return keypoint_rows ? keypoint_rows->size() : 0;
  return database ? database->rows() : 0;
}

index::SearchTree Model::search_tree() const {
  std::vector<int> l(labels.begin(), labels.end());
  return index::SearchTree::from_arrays(database, std::move(l), tree, tree_options);
}

int written_format_version(const Model& m) {
  const bool frame_mean = m.voter && m.voter->rules().frame_mean;
  const bool pyramid = m.params.keypoint_units() &&
                       (m.params.orb_levels != features::kDefaultOrbLevels || m.params.orb_scale != features::kDefaultOrbScale);
  return frame_mean || pyramid || m.assignment.match_ratio > 0.0 ? 6 : 5;
}

namespace {

void write_model_body(hid_t root, const Model& m) {
  h5::write_attr(root, "format", std::string("wmscene-model"));
  h5::write_attr(root, "format_version", int64_t(written_format_version(m)));
  h5::write_attr(root, "tool_version", m.provenance.tool_version);
  h5::write_attr(root, "created", m.provenance.created.empty() ? utc_now_iso8601() : m.provenance.created);
  h5::write_attr(root, "seed", static_cast<int64_t>(m.provenance.seed));

  h5::Handle fg = h5::create_group(root, "features");
  features::write_params(fg.id(), m.params);

  h5::Handle dg = h5::create_group(root, "database");
  h5::write_attr(dg.id(), "rows", static_cast<int64_t>(m.database_rows()));
  if (m.params.keypoint_units()) {  // the descriptors' bits, 4 words a row (version 5)
    h5::write(dg.id(), "bits", features::bits_to_words(*m.keypoint_rows),
              {m.keypoint_rows->size(), static_cast<hsize_t>(features::kOrbWords)});
  } else {
    const features::FeatureSet& db = *m.database;
    h5::write(dg.id(), "hist_indptr", db.hist_indptr);
    h5::write(dg.id(), "hist_indices", db.hist_indices);
    h5::write(dg.id(), "hist_counts", db.hist_counts);
    h5::write(dg.id(), "texture", db.texture, {db.rows(), static_cast<hsize_t>(db.texture_dims)});
  }
  h5::write(dg.id(), "labels", m.labels);
  h5::write(dg.id(), "frame", m.frame_of);

  h5::Handle pg = h5::create_group(root, "percepts");
  std::vector<int32_t> ids;
  std::vector<std::string> names;
  std::vector<uint8_t> colours;
  std::vector<int64_t> sizes, exemplars, frames_indptr{0};
  std::vector<int32_t> frames;
  for (const auto& p : m.percepts) {
    ids.push_back(p.id);
    names.push_back(p.name);
    colours.insert(colours.end(), p.bgr.begin(), p.bgr.end());
    sizes.push_back(p.size);
    exemplars.push_back(p.exemplar);
    frames.insert(frames.end(), p.frames.begin(), p.frames.end());
    frames_indptr.push_back(static_cast<int64_t>(frames.size()));
  }
  h5::write(pg.id(), "id", ids);
  h5::write_strings(pg.id(), "name", names);
  h5::write(pg.id(), "colour_bgr", colours, {m.percepts.size(), 3});
  h5::write(pg.id(), "size", sizes);
  h5::write(pg.id(), "exemplar", exemplars);
  h5::write(pg.id(), "frames_indptr", frames_indptr);
  h5::write(pg.id(), "frames", frames);
  h5::write_attr(pg.id(), "gate_distance", m.assignment.gate_distance);
  h5::write_attr(pg.id(), "max_df", m.assignment.max_df);
  if (m.assignment.min_persistence > 0.0)  // absent: 0, so files without it stay as they were
    h5::write_attr(pg.id(), "min_persistence", m.assignment.min_persistence);
  if (m.assignment.match_ratio > 0.0)  // absent: 0 (off)
    h5::write_attr(pg.id(), "match_ratio", m.assignment.match_ratio);
  {  // version 3: always P entries (infinity: no bound)
    std::vector<double> reach = m.assignment.reach;
    if (reach.empty()) reach.assign(m.percepts.size(), std::numeric_limits<double>::infinity());
    h5::write(pg.id(), "reach", reach);
  }

  if (!m.params.keypoint_units()) {  // a keypoint model has no search tree (exact search, docs/model-format.md)
    h5::Handle tg = h5::create_group(root, "tree");
    h5::write_attr(tg.id(), "branching", int64_t(m.tree.branching));
    h5::write_attr(tg.id(), "leaf_size", int64_t(m.tree.leaf_size));
    h5::write_attr(tg.id(), "seed", static_cast<int64_t>(m.tree_options.seed));
    h5::write_attr(tg.id(), "checks", int64_t(m.tree_options.checks));
    h5::write(tg.id(), "centre", m.tree.centre);
    h5::write(tg.id(), "child_begin", m.tree.child_begin);
    h5::write(tg.id(), "child_count", m.tree.child_count);
    h5::write(tg.id(), "member_begin", m.tree.member_begin);
    h5::write(tg.id(), "member_count", m.tree.member_count);
    h5::write(tg.id(), "label", m.tree.label);
    h5::write(tg.id(), "members", m.tree.members);
  }

  h5::Handle prov = h5::create_group(root, "provenance");
  h5::write_strings(prov.id(), "files", m.provenance.files);
  h5::write_strings(prov.id(), "hashes", m.provenance.hashes);
  h5::write_attr(prov.id(), "options", m.provenance.options.empty() ? std::string("{}") : m.provenance.options);

  if (m.has_classifiers()) {
    h5::Handle cg = h5::create_group(root, "classifiers");
    h5::write_attr(cg.id(), "target_column", m.target_column);
    h5::write_attr(cg.id(), "baseline_input", m.baseline_input);
    h5::write_attr(cg.id(), "chunks", std::string(m.chunks.merge_percepts ? "percepts" : "blobs"));
    h5::write_attr(cg.id(), "connectivity", int64_t(m.chunks.connectivity));
    h5::write_attr(cg.id(), "min_blob_size", int64_t(m.chunks.min_blob_size));
    h5::write_attr(cg.id(), "max_chunks", int64_t(m.chunks.max_chunks));
    if (m.voter) {
      h5::Handle g = h5::create_group(cg.id(), "wm");
      save_voter(g.id(), *m.voter);
    }
    if (m.perceptron) {
      h5::Handle g = h5::create_group(cg.id(), "perceptron");
      save_perceptron(g.id(), *m.perceptron);
    }
    if (m.svm) {
      h5::Handle g = h5::create_group(cg.id(), "svm");
      save_svm(g.id(), *m.svm);
    }
  }
}

}  // namespace

void save_model(const Model& m, const std::string& path) {
  if (m.params.keypoint_units() ? !m.keypoint_rows : !m.database) throw util::Error("save_model: the model has no database");
  // The temporary file first, so that a folder that cannot take it fails before the work. The
  // HDF5 file is built in memory and written by AtomicFile, which checks every write, fsyncs
  // and renames: a full disk ends in an Error naming the path and leaves the earlier file.
  util::AtomicFile out(path);
  std::vector<char> image;
  {
    h5::Handle file = h5::create_memory_file(path);
    write_model_body(file.id(), m);
    image = h5::file_image(file.id(), path);
  }
  out.write(image.data(), image.size());
  out.commit();
}

namespace {

// A layout change of these structs must reach the wire form below (model_fields and its
// helpers); the sizes are checked here to say so when it happens (every member is 8-byte
// aligned, so the sums hold without padding).
static_assert(sizeof(Model) ==
                  sizeof(features::FeatureParams) + sizeof(std::shared_ptr<features::FeatureSet>) +
                      sizeof(std::shared_ptr<const std::vector<features::OrbBits>>) +
                      3 * sizeof(std::vector<int32_t>) + sizeof(index::TreeArrays) +
                      sizeof(index::SearchTreeOptions) + sizeof(Assignment) + sizeof(std::optional<wm::Voter>) +
                      sizeof(std::optional<baselines::Perceptron>) +
                      sizeof(std::optional<baselines::LinearSvm>) + 2 * sizeof(std::string) + sizeof(ChunkSettings) +
                      sizeof(Provenance),
              "Model changed: carry the new field in model_fields (model.cpp), check it in "
              "validate_model, then update this check");
static_assert(sizeof(ChunkSettings) == 4 * sizeof(int), "ChunkSettings changed: carry it in model_fields");
static_assert(sizeof(Assignment) == 4 * sizeof(double) + sizeof(std::vector<double>),
              "Assignment changed: carry the new field in model_fields and the HDF5 /percepts attributes");
static_assert(sizeof(Percept) == 8 + sizeof(std::string) + 8 + 8 + sizeof(std::vector<int32_t>) + 8,
              "Percept changed: carry the new field in percept_fields (model.cpp), then update this check");
static_assert(sizeof(Provenance) == 2 * sizeof(std::vector<std::string>) + 8 + 3 * sizeof(std::string),
              "Provenance changed: carry the new field in provenance_fields (model.cpp), then update this check");
static_assert(sizeof(index::TreeArrays) == 2 * sizeof(int32_t) + 7 * sizeof(std::vector<int64_t>),
              "TreeArrays changed: carry the new field in tree_fields (model.cpp), then update this check");

// The wire form (util/wire.hpp): one list of fields per struct for both directions (IO is a
// wire::Writer with const structs, or a wire::Reader). A new field is one line here.
template <class IO, class P>
void percept_fields(IO& io, P& p) {
  io(p.id);
  io(p.name);
  io(p.bgr);
  io(p.size);
  io(p.frames);
  io(p.exemplar);
}
constexpr size_t kPerceptMinBytes = 4 + 8 + 3 + 8 + 8 + 8;

template <class IO, class P>
void provenance_fields(IO& io, P& p) {
  io(p.files);
  io(p.hashes);
  io(p.seed);
  io(p.tool_version);
  io(p.created);
  io(p.options);
}

template <class IO, class T>
void tree_fields(IO& io, T& t) {
  io(t.branching);
  io(t.leaf_size);
  io(t.centre);
  io(t.child_begin);
  io(t.child_count);
  io(t.member_begin);
  io(t.member_count);
  io(t.label);
  io(t.members);
}

// An optional classifier: a flag, then its wire form (persist.hpp; reading validates).
template <class IO, class C, class Write, class Read>
void classifier_field(IO& io, C& c, const std::string& where, Write write, Read read) {
  bool has = c.has_value();
  io(has);
  if (!has) return;
  if constexpr (IO::kReading)
    c.emplace(read(io, where));
  else
    write(io, *c);
}

template <class IO, class M>
void model_fields(IO& io, M& m, const std::string& where) {
  features::wire_fields(io, m.params);
  if (m.params.keypoint_units()) {  // the descriptors' bits: 32 bytes a row instead of the set's ~770
    if constexpr (IO::kReading) {
      std::vector<uint64_t> words;
      io(words);
      m.keypoint_rows = std::make_shared<const std::vector<features::OrbBits>>(
          features::words_to_bits(words, where + ":/database:bits"));
    } else {
      io(features::bits_to_words(*m.keypoint_rows));
    }
  } else if constexpr (IO::kReading) {
    auto db = std::make_shared<features::FeatureSet>();
    features::wire_set_fields(io, *db);
    m.database = std::move(db);
  } else {
    features::wire_set_fields(io, *m.database);
  }
  io(m.labels);
  io(m.frame_of);
  util::wire::list(io, m.percepts, kPerceptMinBytes, [](IO& i, auto& p) { percept_fields(i, p); });
  tree_fields(io, m.tree);
  // The stored tree options (the others are not in the file either).
  io(m.tree_options.branching);
  io(m.tree_options.leaf_size);
  io(m.tree_options.seed);
  io(m.tree_options.checks);
  io(m.assignment.gate_distance);
  io(m.assignment.max_df);
  io(m.assignment.min_persistence);
  io(m.assignment.match_ratio);
  io(m.assignment.reach);
  const std::string c = where + ":/classifiers";
  classifier_field(io, m.voter, c + "/wm", write_voter, read_voter);
  classifier_field(io, m.perceptron, c + "/perceptron", write_perceptron, read_perceptron);
  classifier_field(io, m.svm, c + "/svm", write_svm, read_svm);
  io(m.target_column);
  io(m.baseline_input);
  io(m.chunks.connectivity);
  io(m.chunks.min_blob_size);
  io(m.chunks.merge_percepts);
  io(m.chunks.max_chunks);
  provenance_fields(io, m.provenance);
}

void check_range(int64_t v, const char* name, const std::string& where, int64_t lo, int64_t hi) {
  if (v < lo || v > hi)
    throw InputError(where + ": attribute '" + name + "' = " + std::to_string(v) + " is outside " +
                     std::to_string(lo) + ".." + std::to_string(hi));
}

constexpr int64_t kMaxRows = 200000000;
constexpr int64_t kMaxPercepts = 1 << 20;

// The HDF5 part of loading: every dataset's type class and shape is checked against the others
// before it is allocated (h5::read), and the CSR of the percepts' frames is checked before it is
// cut; every other check is validate_model's.
Model read_model_hdf5(const std::string& path) {
  h5::Handle file = h5::open_file(path);
  const hid_t root = file.id();
  const std::string& where = path;
  const std::string format = h5::read_attr_string(root, "format", where);
  if (format != "wmscene-model")
    throw InputError(where + ": attribute 'format' is '" + format + "', expected 'wmscene-model'");
  const int64_t version = h5::read_attr_int(root, "format_version", where);
  if (version < kOldestModelFormatVersion || version > kModelFormatVersion)
    throw InputError(where + ": format_version " + std::to_string(version) + " is not supported (this tool reads " +
                     std::to_string(kOldestModelFormatVersion) + ".." + std::to_string(kModelFormatVersion) + ")");
  Model m;
  m.provenance.tool_version = h5::read_attr_string(root, "tool_version", where);
  m.provenance.created = h5::read_attr_string(root, "created", where);
  m.provenance.seed = static_cast<uint64_t>(h5::read_attr_int(root, "seed", where));

  {
    h5::Handle fg = h5::open_group(root, "features", where);
    m.params = features::read_params(fg.id(), where + ":/features");
  }
  {
    const std::string w = where + ":/database";
    h5::Handle dg = h5::open_group(root, "database", where);
    const int64_t rows = h5::read_attr_int(dg.id(), "rows", w);
    check_range(rows, "rows", w, 1, kMaxRows);
    std::shared_ptr<features::FeatureSet> db;  // window models, and keypoint files before version 5
    const hsize_t n = static_cast<hsize_t>(rows);
    if (m.params.keypoint_units() && version >= 5) {  // 4 words a row; any bits are a descriptor
      m.keypoint_rows = std::make_shared<const std::vector<features::OrbBits>>(features::words_to_bits(
          h5::read<uint64_t>(dg.id(), "bits", w, {n, static_cast<hsize_t>(features::kOrbWords)}), w + ":bits"));
    } else {
      db = std::make_shared<features::FeatureSet>();
      db->hist_bins = m.params.hist_bins();
      db->texture_dims = m.params.texture_dims();
      db->window_pixels = m.params.window_pixels();
      db->hist_indptr = h5::read<int64_t>(dg.id(), "hist_indptr", w, {n + 1});
      db->hist_indices = h5::read<int32_t>(dg.id(), "hist_indices", w, {h5::kAny}, nullptr,
                                           static_cast<size_t>(n) * db->window_pixels);
      db->hist_counts = h5::read<uint16_t>(dg.id(), "hist_counts", w, {db->hist_indices.size()});
      db->texture = h5::read<float>(dg.id(), "texture", w, {n, static_cast<hsize_t>(db->texture_dims)});
    }
    m.labels = h5::read<int32_t>(dg.id(), "labels", w, {n});
    m.frame_of = h5::read<int32_t>(dg.id(), "frame", w, {n});
    if (db && m.params.keypoint_units()) {  // an older keypoint file: its CSR rows as bits
      db->Check(w);
      m.keypoint_rows = std::make_shared<const std::vector<features::OrbBits>>(features::pack_bits(*db, w));
      db = nullptr;
    }
    m.database = std::move(db);
  }
  {
    const std::string w = where + ":/percepts";
    h5::Handle pg = h5::open_group(root, "percepts", where);
    std::vector<hsize_t> dims;
    const auto ids = h5::read<int32_t>(pg.id(), "id", w, {h5::kAny}, &dims, kMaxPercepts);
    const hsize_t p = dims[0];
    const auto names = h5::read_strings(pg.id(), "name", w, p);
    if (names.size() != p) throw InputError(w + ":name: length differs from id");
    const auto colours = h5::read<uint8_t>(pg.id(), "colour_bgr", w, {p, 3});
    const auto sizes = h5::read<int64_t>(pg.id(), "size", w, {p});
    const auto exemplars = h5::read<int64_t>(pg.id(), "exemplar", w, {p});
    const auto findptr = h5::read<int64_t>(pg.id(), "frames_indptr", w, {p + 1});
    // Each (percept, frame) pair has at least one database row of that percept in that frame.
    const auto frames = h5::read<int32_t>(pg.id(), "frames", w, {h5::kAny}, nullptr, m.database_rows());
    if (findptr[0] != 0 || findptr[p] != static_cast<int64_t>(frames.size()))
      throw InputError(w + ":frames_indptr: does not cover frames");
    for (hsize_t i = 0; i < p; ++i) {
      Percept q;
      q.id = ids[i];
      q.name = names[i];
      q.bgr = {colours[3 * i], colours[3 * i + 1], colours[3 * i + 2]};
      q.size = sizes[i];
      q.exemplar = exemplars[i];
      if (findptr[i + 1] < findptr[i] || findptr[i + 1] > static_cast<int64_t>(frames.size()))
        throw InputError(w + ":frames_indptr: decreases or runs past frames at entry " + std::to_string(i + 1));
      q.frames.assign(frames.begin() + findptr[i], frames.begin() + findptr[i + 1]);
      m.percepts.push_back(std::move(q));
    }
    if (version >= 2) {  // version 1: Assignment's defaults (no gate, every percept offered)
      m.assignment.gate_distance = h5::read_attr_double(pg.id(), "gate_distance", w);
      m.assignment.max_df = h5::read_attr_double(pg.id(), "max_df", w);
      if (h5::has_attr(pg.id(), "min_persistence"))
        m.assignment.min_persistence = h5::read_attr_double(pg.id(), "min_persistence", w);
    }
    if (h5::has_attr(pg.id(), "match_ratio")) m.assignment.match_ratio = h5::read_attr_double(pg.id(), "match_ratio", w);
    if (version >= 3) {  // versions 1 and 2: no per-percept bound
      m.assignment.reach = h5::read<double>(pg.id(), "reach", w, {p});
      if (std::all_of(m.assignment.reach.begin(), m.assignment.reach.end(), [](double r) { return std::isinf(r) && r > 0; }))
        m.assignment.reach.clear();
    }
  }
  {
  if (!m.params.keypoint_units()) {
    const std::string w = where + ":/tree";
    h5::Handle tg = h5::open_group(root, "tree", where);
    const int64_t branching = h5::read_attr_int(tg.id(), "branching", w);
    const int64_t leaf_size = h5::read_attr_int(tg.id(), "leaf_size", w);
    const int64_t checks = h5::read_attr_int(tg.id(), "checks", w);
    check_range(branching, "branching", w, 2, 64);
    check_range(leaf_size, "leaf_size", w, 1, 1000000);
    check_range(checks, "checks", w, 1, 1000000);
    m.tree.branching = static_cast<int32_t>(branching);
    m.tree.leaf_size = static_cast<int32_t>(leaf_size);
    m.tree_options.branching = m.tree.branching;
    m.tree_options.leaf_size = m.tree.leaf_size;
    m.tree_options.seed = static_cast<uint64_t>(h5::read_attr_int(tg.id(), "seed", w));
    m.tree_options.checks = static_cast<int>(checks);
    const size_t max_nodes = 4 * m.database_rows() + 16;
    m.tree.centre = h5::read<int64_t>(tg.id(), "centre", w, {h5::kAny}, nullptr, max_nodes);
    const hsize_t nodes = m.tree.centre.size();
    m.tree.child_begin = h5::read<int64_t>(tg.id(), "child_begin", w, {nodes});
    m.tree.child_count = h5::read<int32_t>(tg.id(), "child_count", w, {nodes});
    m.tree.member_begin = h5::read<int64_t>(tg.id(), "member_begin", w, {nodes});
    m.tree.member_count = h5::read<int64_t>(tg.id(), "member_count", w, {nodes});
    m.tree.label = h5::read<int32_t>(tg.id(), "label", w, {nodes});
    m.tree.members = h5::read<int64_t>(tg.id(), "members", w, {m.database_rows()});
  }
  }
  {
    const std::string w = where + ":/provenance";
    h5::Handle prov = h5::open_group(root, "provenance", where);
    m.provenance.files = h5::read_strings(prov.id(), "files", w);
    m.provenance.hashes = h5::read_strings(prov.id(), "hashes", w);
    m.provenance.options = h5::read_attr_string(prov.id(), "options", w);
  }
  if (h5::has(root, "classifiers")) {
    const std::string w = where + ":/classifiers";
    h5::Handle cg = h5::open_group(root, "classifiers", where);
    m.target_column = h5::read_attr_string(cg.id(), "target_column", w);
    if (version >= 2) m.baseline_input = h5::read_attr_string(cg.id(), "baseline_input", w);  // 1: presence
    if (h5::has_attr(cg.id(), "chunks")) {  // absent (older files): the paper's blobs
      const std::string c = h5::read_attr_string(cg.id(), "chunks", w);
      if (c != "blobs" && c != "percepts") throw InputError(w + ": attribute 'chunks' must be blobs or percepts, not '" + c + "'");
      m.chunks.merge_percepts = c == "percepts";
    }
    auto small = [&](const char* name, int& out) {
      if (!h5::has_attr(cg.id(), name)) return;
      const int64_t v = h5::read_attr_int(cg.id(), name, w);
      if (v < 0 || v > 1000000) throw InputError(w + ": attribute '" + name + "' is out of range");
      out = int(v);
    };
    small("connectivity", m.chunks.connectivity);
    small("min_blob_size", m.chunks.min_blob_size);
    small("max_chunks", m.chunks.max_chunks);
    if (h5::has(cg.id(), "wm")) {
      h5::Handle g = h5::open_group(cg.id(), "wm", w);
      m.voter = load_voter(g.id(), w + "/wm", version >= 4);
    }
    if (h5::has(cg.id(), "perceptron")) {
      h5::Handle g = h5::open_group(cg.id(), "perceptron", w);
      m.perceptron = load_perceptron(g.id(), w + "/perceptron");
    }
    if (h5::has(cg.id(), "svm")) {
      h5::Handle g = h5::open_group(cg.id(), "svm", w);
      m.svm = load_svm(g.id(), w + "/svm");
    }
  }
  return m;
}

}  // namespace

void validate_model(const Model& m, const std::string& where) {
  features::validate_params(m.params, where + ":/features");
  const bool keypoints = m.params.keypoint_units();
  if (keypoints ? !m.keypoint_rows : !m.database) throw InputError(where + ":/database: missing");
  if (keypoints && m.database) throw InputError(where + ":/database: a keypoint model holds its rows as bits, not as a set");
  const size_t n = m.database_rows();
  const int64_t rows = static_cast<int64_t>(n);
  {
    const std::string w = where + ":/database";
    check_range(rows, "rows", w, 1, kMaxRows);
    if (!keypoints) {  // any bits are a keypoint descriptor
      const features::FeatureSet& db = *m.database;
      if (db.hist_bins != m.params.hist_bins() || db.texture_dims != m.params.texture_dims() ||
          db.window_pixels != m.params.window_pixels())
        throw InputError(w + ": the bins, T or N^2 of the database differ from /features");
      db.Check(w);
    }
    if (m.labels.size() != n || m.frame_of.size() != n)
      throw InputError(w + ": labels or frame: length differs from rows (" + std::to_string(rows) + ")");
  }
  {
    const std::string w = where + ":/percepts";
    const size_t p = m.percepts.size();
    if (p > static_cast<size_t>(kMaxPercepts)) throw InputError(w + ":id: more than " + std::to_string(kMaxPercepts) + " percepts");
    size_t frames = 0;
    for (size_t i = 0; i < p; ++i) {
      const Percept& q = m.percepts[i];
      if (q.id != static_cast<int>(i) + 1) throw InputError(w + ":id: entry " + std::to_string(i) + " is not " + std::to_string(i + 1));
      if (q.name.empty() || q.name.size() > 200) throw InputError(w + ":name: entry " + std::to_string(i) + " is empty or too long");
      if (q.size < 0 || q.size > rows) throw InputError(w + ":size: entry " + std::to_string(i) + " is out of range");
      if (q.exemplar < -1 || q.exemplar >= rows) throw InputError(w + ":exemplar: entry " + std::to_string(i) + " is out of range");
      frames += q.frames.size();
    }
    const double gate = m.assignment.gate_distance, max_df = m.assignment.max_df;
    if (std::isnan(gate) || gate < 0.0) throw InputError(w + ": attribute 'gate_distance' must be a distance >= 0 or inf");
    if (!(max_df > 0.0 && max_df <= 1.0)) throw InputError(w + ": attribute 'max_df' must be in (0, 1]");
    const double mp = m.assignment.min_persistence;
    if (!(mp >= 0.0 && mp <= 1.0)) throw InputError(w + ": attribute 'min_persistence' must be in [0, 1]");
    const double mr = m.assignment.match_ratio;
    if (!(mr == 0.0 || (mr > 0.0 && mr <= 1.0))) throw InputError(w + ": attribute 'match_ratio' must be 0 (off) or in (0, 1]");
    if (mr > 0.0 && !m.params.keypoint_units())
      throw InputError(w + ": attribute 'match_ratio' is for keypoint models (units orb); this model's units are " + m.params.units);
    const auto& reach = m.assignment.reach;
    if (!reach.empty() && reach.size() != m.percepts.size())
      throw InputError(w + ":reach: " + std::to_string(reach.size()) + " entries for " + std::to_string(m.percepts.size()) + " percepts");
    for (size_t i = 0; i < reach.size(); ++i)
      if (std::isnan(reach[i]) || reach[i] < 0.0)
        throw InputError(w + ":reach: entry " + std::to_string(i) + " must be a distance >= 0 or inf");
    // Each (percept, frame) pair has at least one database row of that percept in that frame.
    if (frames > n) throw InputError(w + ":frames: more entries than database rows");
    for (size_t i = 0; i < m.labels.size(); ++i)
      if (m.labels[i] < 0 || m.labels[i] > static_cast<int32_t>(p))
        throw InputError(where + ":/database:labels: row " + std::to_string(i) + " has percept id " +
                         std::to_string(m.labels[i]) + " outside 0.." + std::to_string(p));
  }
  {
    const std::string w = where + ":/tree";
    if (m.params.keypoint_units()) {  // exact search over the descriptors: no tree
      if (!m.tree.centre.empty() || !m.tree.members.empty()) throw InputError(w + ": a keypoint model has no search tree");
    } else {
      check_range(m.tree.branching, "branching", w, 2, 64);
      check_range(m.tree.leaf_size, "leaf_size", w, 1, 1000000);
      check_range(m.tree_options.checks, "checks", w, 1, 1000000);
      if (m.tree_options.branching != m.tree.branching || m.tree_options.leaf_size != m.tree.leaf_size)
        throw InputError(w + ": the tree options differ from the tree's branching / leaf_size");
      if (m.tree.centre.size() > 4 * n + 16) throw InputError(w + ":centre: more nodes than 4 x rows + 16");
      try {
        index::SearchTree::check_arrays(m.database, std::vector<int>(m.labels.begin(), m.labels.end()), m.tree,
                                        m.tree_options);  // every index
      } catch (const InputError& e) {
        throw InputError(w + ": " + e.what());
      }
    }
  }
  for (size_t i = 0; i < m.frame_of.size(); ++i)
    if (m.frame_of[i] < 0 || m.frame_of[i] >= static_cast<int32_t>(std::max<size_t>(m.provenance.files.size(), 1)))
      throw InputError(where + ":/database:frame: row " + std::to_string(i) + " names a frame outside provenance/files");
  // Names and frames of the percepts, then the classifiers' vocabularies against them, so that
  // a model that loads never throws at its first frame.
  const std::vector<std::string> names = m.percept_names();
  std::vector<std::string> sorted = names;
  std::sort(sorted.begin(), sorted.end());
  {
    const std::string w = where + ":/percepts";
    const auto twice = std::adjacent_find(sorted.begin(), sorted.end());
    if (twice != sorted.end()) throw InputError(w + ":name: '" + *twice + "' names two percepts");
    if (std::binary_search(sorted.begin(), sorted.end(), std::string("unassigned")))
      throw InputError(w + ":name: 'unassigned' is the name of label 0, not of a percept");
    const int32_t files = static_cast<int32_t>(std::max<size_t>(m.provenance.files.size(), 1));
    for (size_t i = 0; i < m.percepts.size(); ++i) {
      const auto& f = m.percepts[i].frames;
      for (size_t k = 0; k < f.size(); ++k)
        if (f[k] < 0 || f[k] >= files || (k > 0 && f[k] <= f[k - 1]))
          throw InputError(w + ":frames: percept " + std::to_string(i + 1) + " lists frame " + std::to_string(f[k]) +
                           (f[k] < 0 || f[k] >= files ? " outside provenance/files" : " out of ascending order or twice"));
    }
  }
  if (m.voter) {
    // The voter's vocabulary is the percept table, both ways: a name it lacks would be refused
    // when a chunk of that percept is voted on.
    // Sorted copies: thousands of keypoint percepts make a linear find quadratic.
    std::vector<std::string> vocabulary = m.voter->percepts();
    std::sort(vocabulary.begin(), vocabulary.end());
    for (const auto& name : m.voter->percepts())
      if (!std::binary_search(sorted.begin(), sorted.end(), name))
        throw InputError(where + ":/classifiers/wm: percept '" + name + "' is not in the percept table");
    for (const auto& name : names)
      if (!std::binary_search(vocabulary.begin(), vocabulary.end(), name))
        throw InputError(where + ":/classifiers/wm: percept '" + name + "' of the percept table is not in its vocabulary");
  }
  // The baselines read a presence vector in the order of the percept table.
  auto same_vocabulary = [&](const std::vector<std::string>& v, const std::string& field) {
    if (v == names) return;
    size_t i = 0;
    while (i < v.size() && i < names.size() && v[i] == names[i]) ++i;
    throw InputError(where + field + ":percepts: " +
                     (v.size() != names.size() ? std::to_string(v.size()) + " percepts, the table has " + std::to_string(names.size())
                                               : "entry " + std::to_string(i) + " is '" + v[i] + "', the table's is '" + names[i] + "'"));
  };
  if (m.perceptron) same_vocabulary(m.perceptron->percepts(), ":/classifiers/perceptron");
  if (m.svm) same_vocabulary(m.svm->percepts(), ":/classifiers/svm");
  baselines::check_input(m.baseline_input, where + ":/classifiers: attribute 'baseline_input'");
  const std::string cw = where + ":/classifiers: attribute ";
  if (m.chunks.connectivity != 4 && m.chunks.connectivity != 8) throw InputError(cw + "'connectivity' must be 4 or 8");
  if (m.chunks.min_blob_size < 1 || m.chunks.min_blob_size > 1000000) throw InputError(cw + "'min_blob_size' must be in 1..1000000");
  if (m.chunks.max_chunks < 0 || m.chunks.max_chunks > 1000000) throw InputError(cw + "'max_chunks' must be in 0..1000000");
}

Model load_model_in_process(const std::string& path) {
  Model m = read_model_hdf5(path);
  validate_model(m, path);
  return m;
}

Model load_model(const std::string& path, const util::IsolateOptions& options) {
  util::IsolateOptions o = options;
  o.reader = "the HDF5 reader";
  const util::IsolatedResult r = util::run_isolated_stream(path, [&](const util::ResultSink& out) {
    const Model m = read_model_hdf5(path);
    util::wire::Writer w("model", out);
    model_fields(w, m, std::string());
    w.finish();
  }, o);
  return model_from_wire(r.bytes(), path);
}

std::string model_to_wire(const Model& m) {
  if (m.params.keypoint_units() ? !m.keypoint_rows : !m.database) throw util::Error("model_to_wire: the model has no database");
  util::wire::Writer w("model");
  model_fields(w, m, std::string());
  return w.take();
}

Model model_from_wire(std::string_view bytes, const std::string& where) {
  util::wire::Reader r(bytes, "model", where + ": wire result");
  Model m;
  model_fields(r, m, where);
  r.finish();
  validate_model(m, where);
  return m;
}

}  // namespace wmscene::model
