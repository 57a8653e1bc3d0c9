#pragma once
// Internals shared by the log_import*.cpp sources (not installed): cell helpers and the Importer.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/log_import.hpp"
#include "line_reader.hpp"

namespace flexid::datasets::detail {

// --- Cells and separators (log_import_dialect.cpp) ---------------------------------------------

std::string_view unquote(std::string_view s);
std::string shown(std::string_view s);
CellStatus parse_cell(std::string_view cell, double& out);

enum class Separator { kComma, kWhitespace };

void split(std::string_view line, Separator sep, std::vector<std::string_view>& cells);
bool is_comment_or_blank(std::string_view line);

// --- The importer of one file from another tool ------------------------------------------------

struct Column {
  std::string file_name;  // name in the file (or --columns); "index" for pandas' unnamed index
  std::string name;       // name in the Dataset
  bool keep = true;
  bool mapped = false;
  bool unnamed_index = false;
};

class Importer {
 public:
  Importer(const std::string& path, const LogImportOptions& o) : path_(path), o_(o), lines_(path) {}

  LoadedLog run();  // log_import.cpp

 private:
  std::string at(std::int64_t line) const { return path_ + ":" + std::to_string(line); }
  std::string at(std::int64_t line, std::size_t col) const {
    return at(line) + ":" + std::to_string(col + 1) + " (" + cols_[col].file_name + ")";
  }

  // log_import_columns.cpp
  void check_options() const;
  // log_import_dialect.cpp
  void read_first_line();
  // log_import_columns.cpp
  void name_columns();
  void apply_map();
  void check_names();
  // log_import.cpp
  void read_rows();
  void add_row(const std::vector<std::string_view>& cells, std::int64_t ln, bool terminated);
  std::string names_for_message() const;
  double value(std::size_t row, std::size_t kept_index) const;
  void decide_index();
  LoadedLog assemble();
  double sample_period();

  const std::string& path_;
  const LogImportOptions& o_;
  LineReader lines_;
  std::vector<std::string> warnings_;
  Separator sep_ = Separator::kComma;
  std::vector<std::string_view> cells_;
  std::vector<std::string> first_cells_;  // owned: the line buffer moves on
  std::int64_t first_line_ = 0;
  bool first_terminated_ = true;
  bool header_ = true;
  bool pandas_index_ = false;
  std::vector<Column> cols_;
  std::vector<std::size_t> kept_;  // file columns read
  int time_col_ = -1;              // file column holding time_s, -1: generated
  std::vector<double> values_;     // rows x kept_, row-major
  std::vector<std::int64_t> row_lines_;
  std::size_t rows_ = 0;
  bool done_ = false;
  bool drop_index_ = false;
};

}  // namespace flexid::datasets::detail
