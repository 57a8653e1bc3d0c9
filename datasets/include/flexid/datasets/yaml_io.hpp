#pragma once
// YAML documents for every module's outputs (identified models, controllers, reports, log
// sidecars), written and read through cv::FileStorage. OpenCV stays out of this header.
//
// Files are plain YAML that PyYAML's yaml.safe_load and OpenCV's cv2.FileStorage both read: the
// writer starts them with the standard "%YAML 1.1" directive (OpenCV's own "%YAML:1.0" is
// rejected by PyYAML; cv::FileStorage wants some %YAML line) and writes matrices as sequences
// of rows of plain numbers; +-infinity is .Inf. A file name ending in .json gets the same
// document as JSON (infinity as 1.0e+999). The reader accepts YAML with or without a
// directive, JSON, and OpenCV's "!!opencv-matrix" maps (rows, cols, dt, data), so files written
// by cv::FileStorage directly also load.
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/model/linear_model.hpp"
#include "flexid/model/names.hpp"

namespace flexid::datasets {

enum class DocumentFormat { kYaml, kJson };
/// kJson for a path ending in ".json" (any case), kYaml otherwise.
DocumentFormat format_for_path(const std::string& path);

/// Writes one YAML document in memory, then saves it. Keys are identifiers
/// ([A-Za-z_][A-Za-z0-9_]*) and unique within their map; a violation throws
/// std::invalid_argument naming the key, and so does a NaN (+-infinity is written as .Inf).
class YamlWriter {
 public:
  YamlWriter();
  ~YamlWriter();
  YamlWriter(YamlWriter&&) noexcept;
  YamlWriter& operator=(YamlWriter&&) noexcept;

  void write(std::string_view key, double value);
  void write(std::string_view key, int value);
  void write(std::string_view key, const std::string& value);
  void write(std::string_view key, const char* value) { write(key, std::string(value)); }
  void write(std::string_view key, const Eigen::MatrixXd& value);
  void write(std::string_view key, const std::vector<double>& value);
  void write(std::string_view key, const std::vector<std::string>& value);
  /// Opens a nested map under key; close it with end_map().
  void begin_map(std::string_view key);
  void end_map();

  /// The document so far. Throws std::logic_error while a map is still open.
  std::string str(DocumentFormat format = DocumentFormat::kYaml) const;
  /// Writes str(format_for_path(path)) to path. Refuses (std::runtime_error naming the file) to
  /// replace an existing file unless overwrite is true; the file is written to a temporary and
  /// renamed, so a crash never leaves half a document behind.
  void save(const std::string& path, bool overwrite = false) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Read access to one map of a YAML document. Every error is std::invalid_argument naming the
/// file and the full key path ("model.A") and what was expected.
class YamlReader {
 public:
  /// Throws std::runtime_error when the file cannot be read, std::invalid_argument when it is
  /// not a YAML map.
  static YamlReader open(const std::string& path);
  /// Parses a document held in memory; name is used in error messages.
  static YamlReader parse(const std::string& text, const std::string& name = "<memory>");

  bool has(std::string_view key) const;
  /// Keys of this map in document order.
  std::vector<std::string> keys() const;
  /// Kind of the value under key (false when absent).
  bool is_number(std::string_view key) const;
  bool is_text(std::string_view key) const;
  bool is_map(std::string_view key) const;
  bool is_sequence(std::string_view key) const;

  double number(std::string_view key) const;
  /// Throws when the value is not an integer.
  int integer(std::string_view key) const;
  std::string text(std::string_view key) const;
  /// An opencv-matrix, a sequence of numbers (read as a column) or a sequence of equally long
  /// sequences of numbers (rows).
  Eigen::MatrixXd matrix(std::string_view key) const;
  std::vector<double> numbers(std::string_view key) const;
  std::vector<std::string> texts(std::string_view key) const;
  /// The nested map under key.
  YamlReader child(std::string_view key) const;

  /// The file this document came from.
  const std::string& file() const;
  /// "file: key path" prefix used in error messages, e.g. "model.yaml: model.A".
  std::string where(std::string_view key = {}) const;

  ~YamlReader();
  YamlReader(const YamlReader&);
  YamlReader& operator=(const YamlReader&);

 private:
  struct Impl;
  explicit YamlReader(std::shared_ptr<const Impl> impl);
  std::shared_ptr<const Impl> impl_;
};

/// The bare LinearModel layout (model files are datasets/model_file.hpp; this layout remains for
/// the older files it reads). Writes a LinearModel as keys A B C D Ts (sample period, 0 for
/// continuous time), states, inputs, outputs, state_names, input_names, output_names; under key
/// when non-empty (a nested map), at the current level otherwise.
void write_linear_model(YamlWriter& out, const model::LinearModel& m, std::string_view key = {});
/// Reads what write_linear_model wrote (key empty: the keys of `in` itself).
model::LinearModel read_linear_model(const YamlReader& in, std::string_view key = {});

/// Edit distance and the closest known key (flexid/model/names.hpp), for "did you mean".
using model::closest_key;
using model::edit_distance;

}  // namespace flexid::datasets
