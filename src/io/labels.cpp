#include "io/labels.hpp"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"

namespace wmscene::io {

namespace fs = std::filesystem;
using util::InputError;

namespace {

std::vector<std::string> split_line(const std::string& line, const std::string& where) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
      else if (c == '"') quoted = false;
      else cur += c;
    } else if (c == '"' && cur.empty()) {
      quoted = true;
    } else if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (quoted) throw InputError(where + ": unterminated quote");
  out.push_back(cur);
  for (auto& s : out) {  // trim spaces
    const auto b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
    s = b == std::string::npos ? "" : s.substr(b, e - b + 1);
  }
  return out;
}

// Whether `file` (as written in a CSV whose folder is base) names a path outside base, by the
// paths' text alone (no file system access).
bool leaves_folder(const fs::path& base, const std::string& file) {
  const fs::path f(file);
  if (!f.is_absolute()) {
    const fs::path n = f.lexically_normal();
    return !n.empty() && *n.begin() == "..";
  }
  std::error_code ec;
  const fs::path b = fs::absolute(base.empty() ? fs::path(".") : base, ec).lexically_normal();
  if (ec) return true;
  const fs::path rel = f.lexically_normal().lexically_relative(b);
  return rel.empty() || *rel.begin() == "..";
}

}  // namespace

int LabelTable::column_index(const std::string& column) const {
  for (size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == column) return static_cast<int>(i);
  return -1;
}

std::vector<int> LabelTable::binary_column(const std::string& column) const {
  const int c = column_index(column);
  if (c < 0) {
    std::string have;
    for (const auto& s : columns) have += (have.empty() ? "" : ", ") + s;
    throw InputError(csv_path + ": no column '" + column + "' (columns: " + have + ")");
  }
  std::vector<int> out;
  for (size_t r = 0; r < cells.size(); ++r) {
    const std::string& v = cells[r][static_cast<size_t>(c)];
    if (v != "0" && v != "1")
      throw InputError(csv_path + ": row " + std::to_string(r + 2) + ", column '" + column + "': '" + v +
                       "' is not 0 or 1");
    out.push_back(v == "1");
  }
  return out;
}

int LabelTable::row_of(const std::string& path) const {
  std::error_code ec;
  const auto want = fs::weakly_canonical(path, ec);
  for (size_t r = 0; r < paths.size(); ++r) {
    if (paths[r] == path || files[r] == path) return static_cast<int>(r);
    if (!ec && fs::weakly_canonical(paths[r], ec) == want) return static_cast<int>(r);
  }
  return -1;
}

LabelTable parse_labels(const std::string& text_in, const std::string& csv_path, bool check_files) {
  std::string text = text_in;
  if (text.size() >= 3 && static_cast<unsigned char>(text[0]) == 0xEF &&
      static_cast<unsigned char>(text[1]) == 0xBB && static_cast<unsigned char>(text[2]) == 0xBF)
    text = text.substr(3);
  LabelTable t;
  t.csv_path = csv_path;
  const fs::path base = fs::path(csv_path).parent_path();
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  bool header = true;
  std::set<std::string> seen;
  size_t width = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const std::string where = csv_path + ": line " + std::to_string(line_no);
    auto fields = split_line(line, where);
    if (header) {
      if (fields.empty() || fields[0] != "file") throw InputError(csv_path + ": header must start with 'file'");
      std::set<std::string> names;
      for (size_t i = 1; i < fields.size(); ++i) {
        if (fields[i].empty()) throw InputError(csv_path + ": header column " + std::to_string(i + 1) + " has no name");
        if (!names.insert(fields[i]).second) throw InputError(csv_path + ": header column '" + fields[i] + "' appears twice");
      }
      t.columns.assign(fields.begin() + 1, fields.end());
      width = fields.size();
      header = false;
      continue;
    }
    if (fields.size() != width)
      throw InputError(where + ": " + std::to_string(fields.size()) + " fields, the header has " + std::to_string(width));
    if (fields[0].empty()) throw InputError(where + ": empty file name");
    if (!seen.insert(fields[0]).second) throw InputError(where + ": file '" + fields[0] + "' is listed twice");
    const std::string resolved = fs::path(fields[0]).is_absolute() ? fields[0] : (base / fields[0]).string();
    if (check_files && !fs::exists(resolved))
      throw InputError(where + ": file '" + fields[0] + "' does not exist (looked for " + resolved + ")");
    if (leaves_folder(base, fields[0]) && t.outside++ == 0) t.first_outside = fields[0];
    t.files.push_back(fields[0]);
    t.paths.push_back(resolved);
    t.cells.emplace_back(fields.begin() + 1, fields.end());
  }
  if (header) throw InputError(csv_path + ": empty CSV (no header)");
  return t;
}

LabelTable read_labels(const std::string& csv_path, bool check_files) {
  if (const std::string kind = util::special_file_kind(csv_path); !kind.empty())
    throw InputError(csv_path + ": is " + kind + ", not a label CSV file");
  std::ifstream in(csv_path, std::ios::binary);
  if (!in) throw InputError(csv_path + ": label CSV is missing or unreadable");
  std::ostringstream ss;
  ss << in.rdbuf();
  LabelTable t = parse_labels(ss.str(), csv_path, check_files);
  if (t.outside > 0) {
    const int r = t.row_of(t.first_outside);
    util::log().info("{}: {} of {} files lie outside the CSV's folder (absolute or through '..'), used as written, e.g. '{}' -> {}",
                     csv_path, t.outside, t.files.size(), t.first_outside, r >= 0 ? t.paths[size_t(r)] : t.first_outside);
  }
  return t;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

}  // namespace wmscene::io
