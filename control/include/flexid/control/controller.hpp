#pragma once
// Runtime controllers: one update() per control tick (1 kHz on the rig), no allocation in
// reset()/update() (everything lives in a Workspace made once by make_workspace()). This is the
// one controller interface: the designed controllers here, the rig's open-loop and joint-PD
// controllers (rig/controller.hpp) and the scenario perturbations all implement it, and the rig
// loop runs any of them. Every
// controller saves everything it needs to a record (gains, tables, path parameters, the model it
// came from) and load_controller() rebuilds it, so a file written by `flexid design` runs on the
// rig unchanged. Records go through the abstract RecordWriter/RecordReader below; the YAML
// adapters (datasets::YamlWriter/YamlReader) are header-only templates so that control/ does not
// link datasets/.
#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace flexid::control {

/// One tick's sensor data. The state pointer, when set, is the reconstructed state in the
/// coordinates of the controller's model (used instead of the controller's own observer).
struct Measurement {
  double time_s = 0.0;  ///< Time since the controller's reset.
  double joint_angle_rad = 0.0;
  std::array<double, 3> gauge_curvature_per_m{};
  const double* state = nullptr;
  int state_size = 0;
};

/// Per-run mutable data of a controller, plus what it reports each tick, named like the log
/// columns the rig loop writes them to (docs/log-format.md). NaN: the controller has no such
/// signal; what is finite after reset() decides which of these columns a run's log has.
struct Workspace {
  virtual ~Workspace() = default;
  static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
  double tip_ref_m = kNone;      ///< tip_ref_m: planned / path tip position y_d at this tick.
  double joint_ref_rad = kNone;  ///< joint_ref_rad: the joint reference of a joint loop.
  double gamma_1 = kNone;        ///< ctrl_gamma_1: path variable (path-following controllers).
  double gamma_rate_per_s = kNone;
  /// ctrl_gamma_ref_1: the desired path variable, the timing the path was planned for (the
  /// speed assignment's gamma_d, or the nominal t / tf), against which gamma_1 runs ahead or
  /// behind.
  double gamma_ref_1 = kNone;
  double estimated_tip_m = kNone;  ///< Model output (tip) from the state used this tick.
  long ticks = 0;
};

/// Flat key/value sink (a YAML map). Implementations must reject non-finite numbers.
class RecordWriter {
 public:
  virtual ~RecordWriter() = default;
  virtual void number(std::string_view key, double value) = 0;
  virtual void integer(std::string_view key, int value) = 0;
  virtual void text(std::string_view key, const std::string& value) = 0;
  virtual void matrix(std::string_view key, const Eigen::MatrixXd& value) = 0;
  virtual void begin(std::string_view key) = 0;
  virtual void end() = 0;
};
class RecordReader {
 public:
  virtual ~RecordReader() = default;
  virtual bool has(std::string_view key) const = 0;
  virtual double number(std::string_view key) const = 0;
  virtual int integer(std::string_view key) const = 0;
  virtual std::string text(std::string_view key) const = 0;
  virtual Eigen::MatrixXd matrix(std::string_view key) const = 0;
  virtual std::unique_ptr<RecordReader> child(std::string_view key) const = 0;
  /// "file: key" for error messages.
  virtual std::string where(std::string_view key) const = 0;
  /// The keys present, in document order; empty when the reader cannot list them (then
  /// load_controller cannot refuse unknown keys).
  virtual std::vector<std::string> keys() const { return {}; }
};

class Controller {
 public:
  virtual ~Controller() = default;
  /// "inversion", "pf-imc", "pf-normal", the rig's "open-loop" and "joint-pd": recorded in the
  /// log.
  virtual std::string type() const = 0;
  virtual std::string description() const = 0;
  virtual double sample_period_s() const = 0;
  virtual std::unique_ptr<Workspace> make_workspace() const = 0;
  /// Initializes the workspace from the first measurement (observer at the measured angle).
  virtual void reset(const Measurement& m, Workspace& w) const = 0;
  /// Torque command [N m] for this tick. Does not allocate.
  virtual double update(const Measurement& m, Workspace& w) const = 0;
  /// Gains recorded in the log's controller.gains (typed; a joint-PD controller records kp, kv
  /// and velocity_filter_hz, so `flexid refine` can replay its loop). Empty: none.
  virtual std::map<std::string, double> gains() const { return {}; }
  /// Writes type, sample period and every parameter (throws std::domain_error on a non-finite
  /// value: no NaN is ever written to a controller file).
  virtual void save(RecordWriter& out) const = 0;
};

/// Rebuilds a controller from what save() wrote. Throws std::invalid_argument naming the key,
/// also for a key the controller type does not read (a typo would otherwise be ignored
/// silently), with the closest known key.
std::unique_ptr<Controller> load_controller(const RecordReader& in);

/// Throws std::domain_error naming the key when any entry is not finite.
void require_finite(std::string_view key, const Eigen::MatrixXd& m);
void require_finite(std::string_view key, double v);

/// RecordWriter over any writer with YamlWriter's interface (write(key, double|int|string|
/// MatrixXd), begin_map, end_map).
template <class W>
class YamlRecordWriter final : public RecordWriter {
 public:
  explicit YamlRecordWriter(W& w) : w_(w) {}
  void number(std::string_view key, double value) override {
    require_finite(key, value);
    w_.write(key, value);
  }
  void integer(std::string_view key, int value) override { w_.write(key, value); }
  void text(std::string_view key, const std::string& value) override { w_.write(key, value); }
  void matrix(std::string_view key, const Eigen::MatrixXd& value) override {
    require_finite(key, value);
    w_.write(key, value);
  }
  void begin(std::string_view key) override { w_.begin_map(key); }
  void end() override { w_.end_map(); }

 private:
  W& w_;
};

/// RecordReader over any reader with YamlReader's interface.
template <class R>
class YamlRecordReader final : public RecordReader {
 public:
  explicit YamlRecordReader(R r) : r_(std::move(r)) {}
  bool has(std::string_view key) const override { return r_.has(key); }
  double number(std::string_view key) const override { return r_.number(key); }
  int integer(std::string_view key) const override { return r_.integer(key); }
  std::string text(std::string_view key) const override { return r_.text(key); }
  Eigen::MatrixXd matrix(std::string_view key) const override { return r_.matrix(key); }
  std::unique_ptr<RecordReader> child(std::string_view key) const override {
    return std::make_unique<YamlRecordReader<R>>(r_.child(key));
  }
  std::string where(std::string_view key) const override { return r_.where(key); }
  std::vector<std::string> keys() const override { return r_.keys(); }

 private:
  R r_;
};

}  // namespace flexid::control
