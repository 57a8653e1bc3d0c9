#pragma once
// The events file of a rig log, LOG.events.csv (docs/log-format.md, "Events"): one line per
// datagram the rig link dropped and per sample the loop rejected, with the reason, so a log
// says what happened on the wire even when the controller never saw it. Columns:
//
//   host_time_unix_s,kind,bytes,peer,sequence,value
//
// kind is one of the stable names of rig::EventKind (short, long, corrupt, wrong_version,
// foreign_peer, unauthenticated, handshake, duplicate, out_of_order, superseded, time_anomaly,
// command_echo); peer is IPv4:port ("" when not a datagram); sequence is 0 when unknown; value
// is the sample's device time [s] for time_anomaly, else 0.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace flexid::datasets {

struct EventRow {
  double host_time_unix_s = 0.0;
  std::string_view kind;
  std::uint32_t bytes = 0;
  std::string_view peer;
  std::uint64_t sequence = 0;
  double value = 0.0;
};

/// LOG.events.csv next to LOG.
std::string events_path(const std::string& log_path);

class EventLogWriter {
 public:
  /// Creates the file (never over an existing one unless overwrite) and writes the header.
  /// Throws std::runtime_error naming the file.
  EventLogWriter(const std::string& path, bool overwrite);
  ~EventLogWriter();
  void append(const EventRow& e);
  /// Writes what is buffered; close() also fsyncs. Throws std::runtime_error on IO errors.
  void flush();
  void close();
  std::uint64_t rows_written() const { return rows_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::string buffer_;
  std::uint64_t rows_ = 0;
};

}  // namespace flexid::datasets
