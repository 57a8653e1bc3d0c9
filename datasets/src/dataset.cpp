#include "flexid/datasets/dataset.hpp"

#include <cmath>
#include <set>
#include <stdexcept>

namespace flexid::datasets {

Dataset::Dataset(std::vector<std::string> names, Eigen::MatrixXd data, double sample_period_s)
    : names_(std::move(names)), data_(std::move(data)), ts_(sample_period_s) {
  if (!(ts_ > 0.0) || !std::isfinite(ts_)) {
    throw std::invalid_argument(
        "Dataset: sample period must be a positive number of seconds, got " + std::to_string(ts_));
  }
  if (static_cast<Eigen::Index>(names_.size()) != data_.cols()) {
    throw std::invalid_argument("Dataset: " + std::to_string(names_.size()) + " column names for " +
                                std::to_string(data_.cols()) + " data columns");
  }
  std::set<std::string> seen;
  for (const auto& n : names_) {
    if (n.empty()) throw std::invalid_argument("Dataset: empty column name");
    if (!seen.insert(n).second)
      throw std::invalid_argument("Dataset: duplicate column '" + n + "'");
  }
  for (Eigen::Index j = 0; j < data_.cols(); ++j) {
    for (Eigen::Index i = 0; i < data_.rows(); ++i) {
      if (!std::isfinite(data_(i, j))) {
        throw std::invalid_argument("Dataset: column '" + names_[j] + "' sample " +
                                    std::to_string(i) + " is not finite");
      }
    }
  }
}

bool Dataset::has(std::string_view name) const {
  for (const auto& n : names_) {
    if (n == name) return true;
  }
  return false;
}

int Dataset::index(std::string_view name) const {
  for (std::size_t j = 0; j < names_.size(); ++j) {
    if (names_[j] == name) return static_cast<int>(j);
  }
  std::string present;
  for (const auto& n : names_) present += (present.empty() ? "" : ", ") + n;
  throw std::out_of_range("no column '" + std::string(name) + "' (columns: " + present + ")");
}

Eigen::VectorXd Dataset::column(std::string_view name) const { return data_.col(index(name)); }

Eigen::VectorXd Dataset::time() const {
  if (has(columns::kTime)) return column(columns::kTime);
  return Eigen::VectorXd::LinSpaced(samples(), 0.0, ts_ * (samples() - 1));
}

Dataset Dataset::slice_time(double t0_s, double t1_s) const {
  const Eigen::VectorXd t = time();
  Eigen::Index first = -1, last = -1;
  for (Eigen::Index i = 0; i < t.size(); ++i) {
    if (t(i) >= t0_s && t(i) < t1_s) {
      if (first < 0) first = i;
      last = i;
    }
  }
  if (first < 0) {
    throw std::invalid_argument("time range " + std::to_string(t0_s) + ":" + std::to_string(t1_s) +
                                " s holds no sample (log spans " +
                                std::to_string(t.size() ? t(0) : 0.0) + " to " +
                                std::to_string(t.size() ? t(t.size() - 1) : 0.0) + " s)");
  }
  Dataset out(names_, data_.middleRows(first, last - first + 1), ts_);
  out.metadata = metadata;
  return out;
}

void Dataset::set_column(std::string_view name, const Eigen::Ref<const Eigen::VectorXd>& values) {
  if (values.size() != data_.rows() && data_.cols() > 0) {
    throw std::invalid_argument("Dataset::set_column: '" + std::string(name) + "' has " +
                                std::to_string(values.size()) + " samples, expected " +
                                std::to_string(data_.rows()));
  }
  if (has(name)) {
    data_.col(index(name)) = values;
    return;
  }
  Eigen::MatrixXd grown(values.size(), data_.cols() + 1);
  if (data_.cols() > 0) grown.leftCols(data_.cols()) = data_;
  grown.col(data_.cols()) = values;
  data_ = std::move(grown);
  names_.emplace_back(name);
}

std::string closed_loop_instrument(const Dataset& data, const std::string& input) {
  const std::string ref(columns::kJointReference);
  if (!data.has(ref) || input == ref) return "none";
  const Eigen::VectorXd r = data.column(ref);
  return r.size() > 0 && r.maxCoeff() > r.minCoeff() ? ref : "none";
}

std::string default_output_column(const Dataset& data) {
  return std::string(data.has(columns::kTip) ? columns::kTip : columns::kJointAngle);
}

}  // namespace flexid::datasets
