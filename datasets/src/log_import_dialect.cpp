// Files from other tools: the first content line (header or data, separator) and cell parsing.
#include <algorithm>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "log_import_internal.hpp"

namespace flexid::datasets::detail {

/// A cell without its padding and one pair of double quotes (R and spreadsheets quote text).
std::string_view unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = trim(s.substr(1, s.size() - 2));
  return s;
}

/// Cell text for a message: quoted, and cut short so a garbage line cannot flood the terminal.
std::string shown(std::string_view s) {
  constexpr std::size_t kMax = 60;
  // Appended piece by piece: GCC 12 at -O3 warns (-Wrestrict, a false positive) on
  // "'" + std::string(...) once this function is compiled on its own.
  std::string out = "'";
  out.append(s.substr(0, std::min(s.size(), kMax)));
  if (s.size() <= kMax) return out += "'";
  return out += "...' (" + std::to_string(s.size()) + " characters)";
}

CellStatus parse_cell(std::string_view cell, double& out) {
  return detail::parse_number_cell(unquote(cell), out);
}

void split(std::string_view line, Separator sep, std::vector<std::string_view>& cells) {
  cells.clear();
  if (sep == Separator::kComma) {
    std::size_t pos = 0;
    for (;;) {
      const std::size_t c = line.find(',', pos);
      cells.push_back(
          line.substr(pos, c == std::string_view::npos ? std::string_view::npos : c - pos));
      if (c == std::string_view::npos) return;
      pos = c + 1;
    }
  }
  std::size_t pos = 0;
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (pos < line.size()) {
    while (pos < line.size() && blank(line[pos])) ++pos;
    if (pos >= line.size()) break;
    std::size_t e = pos;
    while (e < line.size() && !blank(line[e])) ++e;
    cells.push_back(line.substr(pos, e - pos));
    pos = e;
  }
}

bool is_comment_or_blank(std::string_view line) {
  line = trim(line);
  return line.empty() || line.front() == '#';
}

// Skips the preamble, comments and blank lines; splits the first content line and decides
// between a header and a first row of numbers.
void Importer::read_first_line() {
  std::string_view line;
  bool terminated = false;
  for (int k = 0; k < o_.skip_lines; ++k) {
    if (!lines_.next(line, terminated)) {
      throw std::invalid_argument(path_ + ": skip_lines (--skip-lines) " +
                                  std::to_string(o_.skip_lines) + " skips the whole file (it has " +
                                  std::to_string(lines_.line_number()) + " lines)");
    }
  }
  for (;;) {
    if (!lines_.next(line, terminated)) {
      throw std::invalid_argument(
          at(lines_.line_number() + 1) + ": " +
          (lines_.line_number() == o_.skip_lines ? "empty file" : "only comments and blank lines") +
          " (expected a header line of column names or lines of numbers)");
    }
    if (lines_.line_number() == 1 && line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);
    if (!is_comment_or_blank(line)) break;
  }
  first_line_ = lines_.line_number();
  first_terminated_ = terminated;
  sep_ = line.find(',') != std::string_view::npos ? Separator::kComma : Separator::kWhitespace;
  if (sep_ == Separator::kWhitespace && line.find(';') != std::string_view::npos) {
    throw std::invalid_argument(at(first_line_) + ": semicolon-separated files are not read " +
                                "(expected cells separated by commas or by spaces/tabs)");
  }
  split(line, sep_, cells_);
  first_cells_.assign(cells_.begin(), cells_.end());

  // pandas' to_csv writes an unnamed index column: the header starts with ','. A data row
  // never has an empty cell, so this is a header even when the other names are numbers
  // (pd.DataFrame(array).to_csv() names the columns 0, 1, 2, ...).
  const bool pandas_index =
      sep_ == Separator::kComma && cells_.size() > 1 && unquote(cells_[0]).empty();
  std::size_t numbers = 0, names = 0, first_number = 0, first_name = 0;
  for (std::size_t j = 0; j < cells_.size(); ++j) {
    double v = 0.0;
    const CellStatus st = parse_cell(cells_[j], v);
    if (st == CellStatus::kOk || st == CellStatus::kNotFinite) {
      if (numbers++ == 0) first_number = j;
    } else if (st == CellStatus::kNotNumber) {
      if (names++ == 0) first_name = j;
    }
  }
  if (pandas_index || numbers == 0) {
    header_ = true;
  } else if (names == 0) {
    header_ = false;
  } else {
    throw std::invalid_argument(
        at(first_line_) + ":" + std::to_string(first_name + 1) +
        ": expected a header line of column names or a line of numbers, got both: cell " +
        std::to_string(first_number + 1) + " " + shown(unquote(cells_[first_number])) +
        " is a number, cell " + std::to_string(first_name + 1) + " " +
        shown(unquote(cells_[first_name])) + " is not (a header of numbers: skip it with " +
        "skip_lines / --skip-lines and name the columns with plain_columns / --columns)");
  }
  if (header_ && !first_terminated_) {
    throw std::invalid_argument(at(first_line_) +
                                ": the file holds only a header line (no data rows)");
  }
  pandas_index_ = pandas_index;
}

}  // namespace flexid::datasets::detail
