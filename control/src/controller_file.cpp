#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "flexid/control/controller.hpp"
#include "flexid/model/names.hpp"
#include "internal.hpp"

// Controller files: the checked values and the model record every controller type writes, and
// load_controller, which dispatches on the type and refuses keys the type did not read.
namespace flexid::control {

void require_finite(std::string_view key, const Eigen::MatrixXd& m) {
  if (!m.allFinite()) {
    throw std::domain_error("controller value '" + std::string(key) +
                            "' has a non-finite entry; refusing to write it");
  }
}
void require_finite(std::string_view key, double v) {
  if (!std::isfinite(v)) {
    throw std::domain_error("controller value '" + std::string(key) +
                            "' is not finite; refusing to write it");
  }
}

namespace detail {

void write_model(RecordWriter& out, const model::LinearModel& m) {
  out.begin("model");
  out.matrix("A", m.a());
  out.matrix("B", m.b());
  out.matrix("C", m.c());
  out.matrix("D", m.d());
  out.number("Ts", m.sample_period_s());
  std::string names;
  for (size_t i = 0; i < m.output_names.size(); ++i) names += (i ? "," : "") + m.output_names[i];
  out.text("output_names", names);
  out.end();
}

model::LinearModel read_model(const RecordReader& in) {
  const auto r = in.child("model");
  model::LinearModel m(r->matrix("A"), r->matrix("B"), r->matrix("C"), r->matrix("D"),
                       r->number("Ts"));
  const std::string names = r->has("output_names") ? r->text("output_names") : "";
  std::stringstream ss(names);
  std::string item;
  while (std::getline(ss, item, ',')) m.output_names.push_back(item);
  return m;
}

}  // namespace detail

namespace {

// Which keys of a controller file the loader consulted: a key it never looked at is unknown to
// the controller type (a typo such as "rate_filter" for "rate_filter_s" would otherwise be
// dropped silently and the default used).
struct KeyLedger {
  struct Map {
    std::vector<std::string> keys;
    std::vector<std::string> where;  // in.where(key), taken while the reader is alive
    std::set<std::string> used;
  };
  std::vector<Map> maps;
};

class TrackingReader final : public RecordReader {
 public:
  TrackingReader(const RecordReader& in, std::shared_ptr<KeyLedger> ledger)
      : in_(in), ledger_(std::move(ledger)), index_(ledger_->maps.size()) {
    KeyLedger::Map m;
    m.keys = in.keys();
    for (const auto& k : m.keys) m.where.push_back(in.where(k));
    ledger_->maps.push_back(std::move(m));
  }
  TrackingReader(std::unique_ptr<RecordReader> owned, std::shared_ptr<KeyLedger> ledger)
      : TrackingReader(*owned, std::move(ledger)) {
    owned_ = std::move(owned);
  }
  bool has(std::string_view k) const override { return mark(k).in_.has(k); }
  double number(std::string_view k) const override { return mark(k).in_.number(k); }
  int integer(std::string_view k) const override { return mark(k).in_.integer(k); }
  std::string text(std::string_view k) const override { return mark(k).in_.text(k); }
  Eigen::MatrixXd matrix(std::string_view k) const override { return mark(k).in_.matrix(k); }
  std::unique_ptr<RecordReader> child(std::string_view k) const override {
    return std::make_unique<TrackingReader>(mark(k).in_.child(k), ledger_);
  }
  std::string where(std::string_view k) const override { return in_.where(k); }
  std::vector<std::string> keys() const override { return in_.keys(); }

 private:
  const TrackingReader& mark(std::string_view k) const {
    ledger_->maps[index_].used.emplace(k);
    return *this;
  }
  std::unique_ptr<RecordReader> owned_;  // declared first: in_ may refer to it
  const RecordReader& in_;
  std::shared_ptr<KeyLedger> ledger_;
  std::size_t index_;
};

std::unique_ptr<Controller> load_by_type(const RecordReader& in) {
  if (!in.has("type")) throw std::invalid_argument(in.where("type") + ": missing controller type");
  const std::string t = in.text("type");
  if (t == "inversion") return detail::load_inversion_controller(in);
  if (t == "pf-imc") return detail::load_imc_controller(in);
  if (t == "pf-normal") return detail::load_normal_form_controller(in);
  throw std::invalid_argument(in.where("type") + ": unknown controller type '" + t +
                              "' (known: inversion, pf-imc, pf-normal)");
}

}  // namespace

std::unique_ptr<Controller> load_controller(const RecordReader& in) {
  auto ledger = std::make_shared<KeyLedger>();
  const TrackingReader tracked(in, ledger);
  std::unique_ptr<Controller> c = load_by_type(tracked);
  for (const KeyLedger::Map& m : ledger->maps) {
    for (std::size_t i = 0; i < m.keys.size(); ++i) {
      if (m.used.count(m.keys[i])) continue;
      const std::vector<std::string> used(m.used.begin(), m.used.end());
      const std::string near = model::closest_key(m.keys[i], used);
      std::string known;
      for (const std::string& k : m.keys) {
        if (m.used.count(k)) known += (known.empty() ? "" : ", ") + k;
      }
      throw std::invalid_argument(
          m.where[i] + ": unknown key '" + m.keys[i] + "' for controller type " + c->type() +
          (near.empty() ? "" : " (did you mean '" + near + "'?)") + " (known here: " + known + ")");
    }
  }
  return c;
}

}  // namespace flexid::control
