#pragma once
// MCAP files (https://mcap.dev/spec, format version 0): the container Foxglove Studio and ROS 2
// read. flexid writes a run's live topics to one on request (`rig run --mcap FILE`, docs/live.md):
// unchunked records, then a summary (schemas, channels, statistics) with its offsets, so that
// indexed readers open it without scanning. CRC fields are 0 ("not computed", as the spec allows).
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>

#include "flexid/datasets/output_file.hpp"

namespace flexid::datasets {

class McapWriter {
 public:
  /// Creates `path` through AtomicFileWriter: nothing is visible until close(), an existing file
  /// is replaced only with overwrite. `library` goes into the header record.
  McapWriter(const std::string& path, bool overwrite, std::string_view library);
  /// Without close() (an exception), the partial file is discarded.
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Schema ids start at 1 (0 means "no schema" in a channel).
  std::uint16_t add_schema(std::string_view name, std::string_view encoding, std::string_view data);
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic,
                            std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  /// A Metadata record (name and key-value pairs: the run's sidecar, for instance).
  void add_metadata(std::string_view name, const std::map<std::string, std::string>& values);
  /// Times in ns (log time: when recorded; publish time: when produced). Sequence numbers count
  /// per channel from 0. Throws std::invalid_argument for an unknown channel.
  void write_message(std::uint16_t channel_id, std::uint64_t log_time_ns,
                     std::uint64_t publish_time_ns, std::string_view data);
  /// Data end, summary, summary offsets, footer, closing magic; then the file appears. Throws
  /// std::runtime_error naming the file on IO errors.
  void close();

  std::uint64_t messages() const { return message_count_; }
  const std::string& path() const { return path_; }

 private:
  struct SchemaRecord {
    std::uint16_t id;
    std::string name, encoding, data;
  };
  struct ChannelRecord {
    std::uint16_t id, schema_id;
    std::string topic, encoding;
    std::map<std::string, std::string> metadata;
    std::uint32_t sequence = 0;
    std::uint64_t messages = 0;
  };
  void record(std::uint8_t opcode, std::string_view content);
  void flush_buffer();

  std::string path_;
  std::unique_ptr<AtomicFileWriter> file_;
  std::string buffer_;
  std::uint64_t offset_ = 0;  ///< Bytes written so far (buffer included).
  std::map<std::uint16_t, SchemaRecord> schemas_;
  std::map<std::uint16_t, ChannelRecord> channels_;
  std::uint32_t metadata_count_ = 0;
  std::uint64_t message_count_ = 0;
  std::uint64_t first_time_ = 0, last_time_ = 0;
  bool closed_ = false;
};

}  // namespace flexid::datasets
