#pragma once
// PhysicalParams to and from YAML (cv::FileStorage). Strict: every key of PhysicalParams must be
// present and no other key may be; a misspelled key is reported with the closest known key.
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/yaml_io.hpp"
#include "flexid/model/params.hpp"

namespace flexid::datasets {

/// The keys of a parameter file, in file order (one per PhysicalParams member; damping_model
/// is the text "modal" or "rayleigh").
const std::vector<std::string>& params_keys();

/// Loads and validates (model::validate) a parameter file, or the parameters of a physical model
/// file (datasets/model_file.hpp). Throws std::invalid_argument naming
/// the file and the missing/unknown key (with the closest known key) or the parameter with a
/// bad value and what was expected; std::runtime_error when the file cannot be read.
model::PhysicalParams load_params(const std::string& path);
/// Validates, then writes every parameter. Refuses to replace an existing file unless overwrite.
void save_params(const std::string& path, const model::PhysicalParams& p, bool overwrite = false);

/// The same, for parameters embedded in a larger document (e.g. a log sidecar's "params" map).
model::PhysicalParams read_params(const YamlReader& in);
void write_params(YamlWriter& out, const model::PhysicalParams& p, std::string_view key = {});

}  // namespace flexid::datasets
