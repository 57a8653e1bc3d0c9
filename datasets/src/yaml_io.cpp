// The bare LinearModel layout (write_linear_model, read_linear_model) over YamlWriter/YamlReader.
#include "flexid/datasets/yaml_io.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace flexid::datasets {

void write_linear_model(YamlWriter& out, const model::LinearModel& m, std::string_view key) {
  if (!key.empty()) out.begin_map(key);
  out.write("states", m.states());
  out.write("inputs", m.inputs());
  out.write("outputs", m.outputs());
  out.write("Ts", m.sample_period_s());
  out.write("A", m.a());
  out.write("B", m.b());
  out.write("C", m.c());
  out.write("D", m.d());
  out.write("state_names", m.state_names);
  out.write("input_names", m.input_names);
  out.write("output_names", m.output_names);
  if (!key.empty()) out.end_map();
}

model::LinearModel read_linear_model(const YamlReader& in, std::string_view key) {
  if (!key.empty()) return read_linear_model(in.child(key));
  const int n = in.integer("states"), nu = in.integer("inputs"), ny = in.integer("outputs");
  const auto sized = [&](const char* name, int rows, int cols) {
    Eigen::MatrixXd m = in.matrix(name);
    if (m.size() == 0 && rows * cols == 0)
      return Eigen::MatrixXd(Eigen::MatrixXd::Zero(rows, cols));
    if (m.rows() != rows || m.cols() != cols) {
      throw std::invalid_argument(in.where(name) + ": expected a " + std::to_string(rows) + "x" +
                                  std::to_string(cols) + " matrix (states " + std::to_string(n) +
                                  ", inputs " + std::to_string(nu) + ", outputs " +
                                  std::to_string(ny) + "), got " + std::to_string(m.rows()) + "x" +
                                  std::to_string(m.cols()));
    }
    return m;
  };
  const double ts = in.number("Ts");
  if (!(ts >= 0.0))
    throw std::invalid_argument(in.where("Ts") + ": expected a sample period >= 0 s");
  model::LinearModel m;
  try {
    m = model::LinearModel(sized("A", n, n), sized("B", n, nu), sized("C", ny, n),
                           sized("D", ny, nu), ts);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(in.where() + ": " + e.what());
  }
  const auto names = [&](const char* k, int count) {
    std::vector<std::string> v = in.has(k) ? in.texts(k) : std::vector<std::string>{};
    if (!v.empty() && static_cast<int>(v.size()) != count) {
      throw std::invalid_argument(in.where(k) + ": expected " + std::to_string(count) +
                                  " names, got " + std::to_string(v.size()));
    }
    return v;
  };
  m.state_names = names("state_names", n);
  m.input_names = names("input_names", nu);
  m.output_names = names("output_names", ny);
  return m;
}

}  // namespace flexid::datasets
