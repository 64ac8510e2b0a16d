// Label CSVs (DESIGN.md): header `file,<column>,...`, `file` relative to the CSV's folder,
// 0/1 label columns (other columns, e.g. poses, are kept as text). Accepts a UTF-8 BOM and CRLF.
//
// Paths that leave the CSV's folder: an absolute `file` is used as it is, a relative one is
// joined to the CSV's folder as written, `..` included (so `../other/a.jpg` names a file beside
// that folder, as the operating system resolves it, symlinks included). Both are accepted
// (manifests of frames kept elsewhere are common) and counted in LabelTable::outside;
// read_labels says how many with one info line naming the first. The files are then read by
// the image loader like any other (a FIFO or device is refused there without being opened).
#pragma once
#include <map>
#include <string>
#include <vector>

namespace wmscene::io {

struct LabelTable {
  std::string csv_path;
  std::vector<std::string> columns;  // after `file`
  std::vector<std::string> files;    // as written in the CSV
  std::vector<std::string> paths;    // resolved against the CSV's folder
  std::vector<std::vector<std::string>> cells;  // [row][column]
  // Rows whose file lies outside the CSV's folder (absolute elsewhere, or climbing out with
  // `..`), by a lexical check of the paths; first_outside is the first of them as written.
  size_t outside = 0;
  std::string first_outside;

  int column_index(const std::string& column) const;  // -1 when absent
  // The 0/1 values of a column; InputError naming the CSV, row and column for other values
  // and for a missing column.
  std::vector<int> binary_column(const std::string& column) const;
  // Row of a file (matched on the resolved path or the written name), -1 when absent.
  int row_of(const std::string& path) const;
};

// Parses the CSV text (csv_path names it in errors and resolves `file`). Checks: a `file`
// header, no empty or duplicate header names, every row with the header's field count, no
// duplicate files; with check_files, every file exists.
LabelTable parse_labels(const std::string& text, const std::string& csv_path, bool check_files);
// Reads and parses the file (InputError naming it when missing, unreadable or not a regular
// file: a FIFO is refused before it is opened); logs the rows outside the CSV's folder.
LabelTable read_labels(const std::string& csv_path, bool check_files = true);

// One CSV field as written: a field holding a comma, a quote or a line break is quoted, its
// quotes doubled (RFC 4180); parse_labels reads it back as it was.
std::string csv_field(const std::string& s);

}  // namespace wmscene::io
