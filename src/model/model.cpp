#include "model/model.hpp"

#include <cmath>
#include <ctime>

#include "features/features_file.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/h5.hpp"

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

index::SearchTree Model::search_tree() const {
  std::vector<int> l(labels.begin(), labels.end());
  return index::SearchTree::from_arrays(database, std::move(l), tree, tree_options);
}

namespace {

void write_model_body(hid_t root, const Model& m) {
  h5::write_attr(root, "format", std::string("wmscene-model"));
  h5::write_attr(root, "format_version", int64_t(kModelFormatVersion));
  h5::write_attr(root, "tool_version", m.provenance.tool_version);
  h5::write_attr(root, "created", m.provenance.created.empty() ? utc_now_iso8601() : m.provenance.created);
  h5::write_attr(root, "seed", static_cast<int64_t>(m.provenance.seed));

  h5::Handle fg = h5::create_group(root, "features");
  features::write_params(fg.id(), m.params);

  const features::FeatureSet& db = *m.database;
  h5::Handle dg = h5::create_group(root, "database");
  h5::write_attr(dg.id(), "rows", static_cast<int64_t>(db.rows()));
  h5::write(dg.id(), "hist_indptr", db.hist_indptr);
  h5::write(dg.id(), "hist_indices", db.hist_indices);
  h5::write(dg.id(), "hist_counts", db.hist_counts);
  h5::write(dg.id(), "texture", db.texture, {db.rows(), static_cast<hsize_t>(db.texture_dims)});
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

  h5::Handle prov = h5::create_group(root, "provenance");
  h5::write_strings(prov.id(), "files", m.provenance.files);
  h5::write_strings(prov.id(), "hashes", m.provenance.hashes);
  h5::write_attr(prov.id(), "options", m.provenance.options.empty() ? std::string("{}") : m.provenance.options);

  if (m.voter || m.perceptron || m.svm) {
    h5::Handle cg = h5::create_group(root, "classifiers");
    h5::write_attr(cg.id(), "target_column", m.target_column);
    if (m.voter) {
      h5::Handle g = h5::create_group(cg.id(), "wm");
      m.voter->save(g.id());
    }
    if (m.perceptron) {
      h5::Handle g = h5::create_group(cg.id(), "perceptron");
      m.perceptron->save(g.id());
    }
    if (m.svm) {
      h5::Handle g = h5::create_group(cg.id(), "svm");
      m.svm->save(g.id());
    }
  }
}

int64_t bounded_int(hid_t obj, const char* name, const std::string& where, int64_t lo, int64_t hi) {
  const int64_t v = h5::read_attr_int(obj, name, where);
  if (v < lo || v > hi)
    throw InputError(where + ": attribute '" + name + "' = " + std::to_string(v) + " is outside " +
                     std::to_string(lo) + ".." + std::to_string(hi));
  return v;
}

}  // namespace

void save_model(const Model& m, const std::string& path) {
  if (!m.database) throw util::Error("save_model: the model has no database");
  util::AtomicFile out(path);
  {
    h5::Handle file = h5::create_file(out.temp_path());
    write_model_body(file.id(), m);
    if (H5Fflush(file.id(), H5F_SCOPE_GLOBAL) < 0) throw util::Error(path + ": cannot flush the model file");
  }
  out.commit();
}

Model load_model(const std::string& path) {
  h5::Handle file = h5::open_file(path);
  const hid_t root = file.id();
  const std::string& where = path;
  const std::string format = h5::read_attr_string(root, "format", where);
  if (format != "wmscene-model")
    throw InputError(where + ": attribute 'format' is '" + format + "', expected 'wmscene-model'");
  const int64_t version = h5::read_attr_int(root, "format_version", where);
  if (version != kModelFormatVersion)
    throw InputError(where + ": format_version " + std::to_string(version) + " is not supported (this tool reads " +
                     std::to_string(kModelFormatVersion) + ")");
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
    const int64_t rows = bounded_int(dg.id(), "rows", w, 1, 200000000);
    auto db = std::make_shared<features::FeatureSet>();
    db->hist_bins = m.params.hist_bins();
    db->texture_dims = m.params.texture_dims();
    db->window_pixels = m.params.window * m.params.window;
    const hsize_t n = static_cast<hsize_t>(rows);
    db->hist_indptr = h5::read<int64_t>(dg.id(), "hist_indptr", w, {n + 1});
    db->hist_indices = h5::read<int32_t>(dg.id(), "hist_indices", w, {h5::kAny}, nullptr,
                                         static_cast<size_t>(n) * db->window_pixels);
    db->hist_counts = h5::read<uint16_t>(dg.id(), "hist_counts", w, {db->hist_indices.size()});
    db->texture = h5::read<float>(dg.id(), "texture", w, {n, static_cast<hsize_t>(db->texture_dims)});
    db->Check(w);
    m.labels = h5::read<int32_t>(dg.id(), "labels", w, {n});
    m.frame_of = h5::read<int32_t>(dg.id(), "frame", w, {n});
    m.database = std::move(db);
  }
  {
    const std::string w = where + ":/percepts";
    h5::Handle pg = h5::open_group(root, "percepts", where);
    std::vector<hsize_t> dims;
    const auto ids = h5::read<int32_t>(pg.id(), "id", w, {h5::kAny}, &dims, 1 << 20);
    const hsize_t p = dims[0];
    const auto names = h5::read_strings(pg.id(), "name", w, p);
    if (names.size() != p) throw InputError(w + ":name: length differs from id");
    const auto colours = h5::read<uint8_t>(pg.id(), "colour_bgr", w, {p, 3});
    const auto sizes = h5::read<int64_t>(pg.id(), "size", w, {p});
    const auto exemplars = h5::read<int64_t>(pg.id(), "exemplar", w, {p});
    const auto findptr = h5::read<int64_t>(pg.id(), "frames_indptr", w, {p + 1});
    const int64_t rows = static_cast<int64_t>(m.database->rows());
    // Each (percept, frame) pair has at least one database row of that percept in that frame.
    const auto frames = h5::read<int32_t>(pg.id(), "frames", w, {h5::kAny}, nullptr, static_cast<size_t>(rows));
    if (findptr[0] != 0 || findptr[p] != static_cast<int64_t>(frames.size()))
      throw InputError(w + ":frames_indptr: does not cover frames");
    for (hsize_t i = 0; i < p; ++i) {
      Percept q;
      q.id = ids[i];
      if (q.id != static_cast<int>(i) + 1) throw InputError(w + ":id: entry " + std::to_string(i) + " is not " + std::to_string(i + 1));
      q.name = names[i];
      if (q.name.empty() || q.name.size() > 200) throw InputError(w + ":name: entry " + std::to_string(i) + " is empty or too long");
      q.bgr = {colours[3 * i], colours[3 * i + 1], colours[3 * i + 2]};
      q.size = sizes[i];
      if (q.size < 0 || q.size > rows) throw InputError(w + ":size: entry " + std::to_string(i) + " is out of range");
      q.exemplar = exemplars[i];
      if (q.exemplar < -1 || q.exemplar >= rows) throw InputError(w + ":exemplar: entry " + std::to_string(i) + " is out of range");
      if (findptr[i + 1] < findptr[i] || findptr[i + 1] > static_cast<int64_t>(frames.size()))
        throw InputError(w + ":frames_indptr: decreases or runs past frames at entry " + std::to_string(i + 1));
      q.frames.assign(frames.begin() + findptr[i], frames.begin() + findptr[i + 1]);
      m.percepts.push_back(std::move(q));
    }
    for (size_t i = 0; i < m.labels.size(); ++i)
      if (m.labels[i] < 0 || m.labels[i] > static_cast<int32_t>(p))
        throw InputError(where + ":/database:labels: row " + std::to_string(i) + " has percept id " +
                         std::to_string(m.labels[i]) + " outside 0.." + std::to_string(p));
  }
  {
    const std::string w = where + ":/tree";
    h5::Handle tg = h5::open_group(root, "tree", where);
    m.tree.branching = static_cast<int32_t>(bounded_int(tg.id(), "branching", w, 2, 64));
    m.tree.leaf_size = static_cast<int32_t>(bounded_int(tg.id(), "leaf_size", w, 1, 1000000));
    m.tree_options.branching = m.tree.branching;
    m.tree_options.leaf_size = m.tree.leaf_size;
    m.tree_options.seed = static_cast<uint64_t>(h5::read_attr_int(tg.id(), "seed", w));
    m.tree_options.checks = static_cast<int>(bounded_int(tg.id(), "checks", w, 1, 1000000));
    const size_t max_nodes = 4 * m.database->rows() + 16;
    m.tree.centre = h5::read<int64_t>(tg.id(), "centre", w, {h5::kAny}, nullptr, max_nodes);
    const hsize_t nodes = m.tree.centre.size();
    m.tree.child_begin = h5::read<int64_t>(tg.id(), "child_begin", w, {nodes});
    m.tree.child_count = h5::read<int32_t>(tg.id(), "child_count", w, {nodes});
    m.tree.member_begin = h5::read<int64_t>(tg.id(), "member_begin", w, {nodes});
    m.tree.member_count = h5::read<int64_t>(tg.id(), "member_count", w, {nodes});
    m.tree.label = h5::read<int32_t>(tg.id(), "label", w, {nodes});
    m.tree.members = h5::read<int64_t>(tg.id(), "members", w, {m.database->rows()});
    try {
      (void)m.search_tree();  // validates every index
    } catch (const InputError& e) {
      throw InputError(w + ": " + e.what());
    }
  }
  {
    const std::string w = where + ":/provenance";
    h5::Handle prov = h5::open_group(root, "provenance", where);
    m.provenance.files = h5::read_strings(prov.id(), "files", w);
    m.provenance.hashes = h5::read_strings(prov.id(), "hashes", w);
    m.provenance.options = h5::read_attr_string(prov.id(), "options", w);
    for (size_t i = 0; i < m.frame_of.size(); ++i)
      if (m.frame_of[i] < 0 || m.frame_of[i] >= static_cast<int32_t>(std::max<size_t>(m.provenance.files.size(), 1)))
        throw InputError(where + ":/database:frame: row " + std::to_string(i) + " names a frame outside provenance/files");
  }
  if (h5::has(root, "classifiers")) {
    const std::string w = where + ":/classifiers";
    h5::Handle cg = h5::open_group(root, "classifiers", where);
    m.target_column = h5::read_attr_string(cg.id(), "target_column", w);
    if (h5::has(cg.id(), "wm")) {
      h5::Handle g = h5::open_group(cg.id(), "wm", w);
      m.voter = wm::Voter::load(g.id(), w + "/wm");
      for (const auto& name : m.voter->percepts()) {
        bool known = false;
        for (const auto& p : m.percepts) known = known || p.name == name;
        if (!known) throw InputError(w + "/wm: percept '" + name + "' is not in the percept table");
      }
    }
    if (h5::has(cg.id(), "perceptron")) {
      h5::Handle g = h5::open_group(cg.id(), "perceptron", w);
      m.perceptron = baselines::Perceptron::load(g.id(), w + "/perceptron");
    }
    if (h5::has(cg.id(), "svm")) {
      h5::Handle g = h5::open_group(cg.id(), "svm", w);
      m.svm = baselines::LinearSvm::load(g.id(), w + "/svm");
    }
  }
  return m;
}

}  // namespace wmscene::model
