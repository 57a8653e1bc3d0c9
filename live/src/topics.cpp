#include "flexid/live/topics.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "flexid/datasets/dataset.hpp"
#include "flexid/ident/refine.hpp"
#include "flexid/version.hpp"

namespace flexid::live {
namespace {

std::uint64_t unix_now_ns() {
  return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                        std::chrono::system_clock::now().time_since_epoch())
                                        .count());
}

int column_index(const std::vector<std::string>& columns, std::string_view name) {
  const auto it = std::find(columns.begin(), columns.end(), name);
  return it == columns.end() ? -1 : static_cast<int>(it - columns.begin());
}

}  // namespace

std::string RigTopics::signals_schema(const std::vector<std::string>& columns) {
  std::string s =
      "{\"title\":\"flexid.RigSignals\",\"description\":\"One sample of the rig loop: the "
      "log's columns (docs/log-format.md)\",\"type\":\"object\",\"properties\":{";
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) s += ',';
    append_json_string(s, columns[i]);
    s += ":{\"type\":[\"number\",\"null\"]}";
  }
  return s + "}}";
}

std::string RigTopics::status_schema() {
  return "{\"title\":\"flexid.RigStatus\",\"type\":\"object\",\"properties\":{"
         "\"time_s\":{\"type\":\"number\"},"
         "\"state\":{\"type\":\"string\",\"enum\":[\"running\",\"ramping down\",\"stopped\"]},"
         "\"trip\":{\"type\":\"string\",\"description\":\"rig::Trip: none, joint limit, ...\"},"
         "\"torque_limited\":{\"type\":\"boolean\",\"description\":\"the safety filter changed "
         "the command since the last status\"},"
         "\"deadline_misses\":{\"type\":\"integer\",\"description\":\"samples whose latency "
         "exceeded the period, so far\"},"
         "\"max_latency_s\":{\"type\":\"number\",\"description\":\"largest sensor-to-command "
         "latency since the last status\"},"
         "\"samples\":{\"type\":\"integer\"},"
         "\"ring_overflows\":{\"type\":\"integer\"},"
         "\"stop_reason\":{\"type\":\"string\"}}}";
}

std::string RigTopics::rls_schema() {
  return "{\"title\":\"flexid.LiveRls\",\"type\":\"object\",\"properties\":{"
         "\"time_s\":{\"type\":\"number\"},"
         "\"updates\":{\"type\":\"integer\"},"
         "\"covariance_trace\":{\"type\":\"number\"},"
         "\"frequencies_hz\":{\"type\":\"array\",\"items\":{\"type\":\"number\"}},"
         "\"damping_ratios\":{\"type\":\"array\",\"items\":{\"type\":\"number\"}}}}";
}

std::uint64_t RigTopics::stamp(double t) const {
  return start_unix_ns_ + static_cast<std::uint64_t>(std::max(0.0, t - t0_) * 1e9 + 0.5);
}

RigTopics::RigTopics(MessageSink& sink, const RigTopicsOptions& options)
    : sink_(sink), options_(options) {}

void RigTopics::start(const std::vector<std::string>& columns, double sample_period_s) {
  columns_ = columns;
  ts_ = sample_period_s;
  const double fs = 1.0 / ts_;
  signal_every_ =
      options_.max_signal_rate_hz > 0
          ? std::max(1, static_cast<int>(std::ceil(fs / options_.max_signal_rate_hz - 1e-9)))
          : 1;
  status_every_ = std::max(1, static_cast<int>(std::lround(fs / options_.status_rate_hz)));
  latency_col_ = column_index(columns, datasets::columns::kLatency);
  torque_col_ = column_index(columns, datasets::columns::kTorque);
  torque_cmd_col_ = column_index(columns, datasets::columns::kTorqueCommand);
  signals_channel_ =
      sink_.add_channel({0, "/rig/signals", "flexid.RigSignals", signals_schema(columns)});
  status_channel_ = sink_.add_channel({0, "/rig/status", "flexid.RigStatus", status_schema()});
  rls_channel_ = sink_.add_channel({0, "/rig/rls", "flexid.LiveRls", rls_schema()});
  start_unix_ns_ = unix_now_ns();
  first_ = true;
  json_.reserve(64 + 24 * columns.size());
}

void RigTopics::sample(const double* row, rig::Trip trip) {
  const double t = row[0];
  if (first_) {
    t0_ = t;
    first_ = false;
  }
  last_t_ = t;
  ++rows_;
  // The status' figures see every sample, whatever the signal rate.
  if (latency_col_ >= 0) {
    const double lat = row[latency_col_];
    if (datasets::is_deadline_miss(lat, ts_)) ++misses_;
    max_latency_s_ = std::max(max_latency_s_, lat);
  }
  if (torque_col_ >= 0 && torque_cmd_col_ >= 0 &&
      std::abs(row[torque_col_] - row[torque_cmd_col_]) > 1e-12) {
    torque_limited_ = true;
  }
  trip_ = trip;
  if ((rows_ - 1) % signal_every_ == 0) {
    json_.clear();
    json_ += '{';
    for (std::size_t i = 0; i < columns_.size(); ++i) {
      if (i) json_ += ',';
      append_json_string(json_, columns_[i]);
      json_ += ':';
      append_json_number(json_, row[i]);
    }
    json_ += '}';
    sink_.message(signals_channel_, stamp(t), json_);
    ++signals_;
  }
  if ((rows_ - 1) % status_every_ == 0) publish_status(t, false, {});
}

void RigTopics::publish_status(double t, bool final, std::string_view stop_reason) {
  json_.clear();
  json_ += "{\"time_s\":";
  append_json_number(json_, t);
  const char* state = final ? "stopped" : trip_ == rig::Trip::kNone ? "running" : "ramping down";
  json_ += ",\"state\":\"";
  json_ += state;
  json_ += "\",\"trip\":";
  append_json_string(json_, rig::to_string(trip_));
  json_ += ",\"torque_limited\":";
  json_ += torque_limited_ ? "true" : "false";
  json_ += ",\"deadline_misses\":" + std::to_string(misses_);
  json_ += ",\"max_latency_s\":";
  append_json_number(json_, max_latency_s_);
  json_ += ",\"samples\":" + std::to_string(rows_);
  json_ += ",\"ring_overflows\":" + std::to_string(ring_overflows_);
  if (final) {
    json_ += ",\"stop_reason\":";
    append_json_string(json_, stop_reason);
  }
  json_ += '}';
  sink_.message(status_channel_, stamp(t), json_);
  max_latency_s_ = 0.0;
  torque_limited_ = false;
}

void RigTopics::progress(const ident::LiveRls* rls, std::uint64_t ring_overflows) {
  ring_overflows_ = ring_overflows;
  if (rls == nullptr || first_) return;
  json_.clear();
  json_ += "{\"time_s\":";
  append_json_number(json_, last_t_);
  json_ += ",\"updates\":" + std::to_string(rls->updates());
  json_ += ",\"covariance_trace\":";
  append_json_number(json_, rls->covariance_trace());
  const ident::ModalEstimate m = rls->modes();
  json_ += ",\"frequencies_hz\":[";
  for (std::size_t i = 0; i < m.frequencies_rad_s.size(); ++i) {
    if (i) json_ += ',';
    append_json_number(json_, m.frequencies_rad_s[i] / (2.0 * M_PI));
  }
  json_ += "],\"damping_ratios\":[";
  for (std::size_t i = 0; i < m.damping_ratios.size(); ++i) {
    if (i) json_ += ',';
    append_json_number(json_, m.damping_ratios[i]);
  }
  json_ += "]}";
  sink_.message(rls_channel_, stamp(last_t_), json_);
}

void RigTopics::finish(const rig::RunReport& report) {
  trip_ = report.trip;
  ring_overflows_ = report.ring_overflows;
  publish_status(last_t_, true, report.stop_reason);
}

McapSink::McapSink(const std::string& path, bool overwrite,
                   std::map<std::string, std::string> run_metadata, datasets::McapOptions options)
    : writer_(path, overwrite, "flexid " FLEXID_VERSION, options) {
  if (!run_metadata.empty()) writer_.add_metadata("flexid.run", run_metadata);
}

std::uint32_t McapSink::add_channel(const Channel& c) {
  const std::uint16_t schema = writer_.add_schema(c.schema_name, "jsonschema", c.schema);
  return writer_.add_channel(schema, c.topic, "json");
}

void McapSink::message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) {
  writer_.write_message(static_cast<std::uint16_t>(channel), time_ns, time_ns, json);
}

void McapSink::finish() { writer_.close(); }

}  // namespace flexid::live
