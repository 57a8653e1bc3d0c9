#pragma once
// MCAP files (https://mcap.dev/spec, format version 0): the container Foxglove Studio and ROS 2
// read. flexid writes a run's live topics to one on request (`rig run --mcap FILE`, docs/live.md)
// the way the reference writers do: messages in chunks (zstd-compressed by default), each chunk
// followed by its message indexes, then a summary (schemas, channels, statistics, chunk and
// metadata indexes) with its offsets, so that an indexed reader opens the file and seeks to any
// time without scanning it. Every CRC is computed (chunks, data section, summary).
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/output_file.hpp"

namespace flexid::datasets {

enum class McapCompression { kNone, kZstd };

/// "none" or "zstd"; anything else throws std::invalid_argument naming what was expected.
McapCompression parse_mcap_compression(std::string_view name);

struct McapOptions {
  /// Chunk records' compression: zstd (what ROS 2 and the mcap CLI write) or none.
  McapCompression compression = McapCompression::kZstd;
  /// A chunk is closed once its uncompressed records reach this size (the reference writers'
  /// default, 1 MiB). Smaller chunks seek more finely and cost more index.
  std::size_t chunk_size_bytes = std::size_t{1} << 20;
  /// zstd level (1 fastest .. 19); 3 is zstd's own default.
  int zstd_level = 3;
};

class McapWriter {
 public:
  /// Creates `path` through AtomicFileWriter: nothing is visible until close(), an existing file
  /// is replaced only with overwrite. `library` goes into the header record.
  McapWriter(const std::string& path, bool overwrite, std::string_view library,
             McapOptions options = {});
  /// Without close() (an exception), the partial file is discarded.
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Schema ids start at 1 (0 means "no schema" in a channel).
  std::uint16_t add_schema(std::string_view name, std::string_view encoding, std::string_view data);
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic,
                            std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  /// A Metadata record (name and key-value pairs: the run's sidecar, for instance), written to
  /// the data section at once (metadata may not sit in a chunk) and indexed in the summary.
  void add_metadata(std::string_view name, const std::map<std::string, std::string>& values);
  /// Times in ns (log time: when recorded; publish time: when produced). Sequence numbers count
  /// per channel from 0. Throws std::invalid_argument for an unknown channel. A channel's
  /// schema and channel records go into the chunk of its first message.
  void write_message(std::uint16_t channel_id, std::uint64_t log_time_ns,
                     std::uint64_t publish_time_ns, std::string_view data);
  /// The last chunk, data end, summary, summary offsets, footer, closing magic; then the file
  /// appears. Throws std::runtime_error naming the file on IO errors.
  void close();

  std::uint64_t messages() const { return message_count_; }
  std::uint32_t chunks() const { return static_cast<std::uint32_t>(chunk_indexes_.size()); }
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
  struct ChunkIndexRecord {
    std::uint64_t start_time, end_time, offset, length;
    std::map<std::uint16_t, std::uint64_t> message_index_offsets;
    std::uint64_t message_index_length, compressed_size, uncompressed_size;
  };
  struct MetadataIndexRecord {
    std::uint64_t offset, length;
    std::string name;
  };
  struct Compressor;  ///< zstd's compression context (RAII), reused for every chunk.

  /// One record into the file (through buffer_), counted in the data-section CRC before the
  /// data end and in the summary CRC after it. Its content is `content` then `tail` (a chunk's
  /// records, appended once rather than copied into the content first).
  void record(std::uint8_t opcode, std::string_view content, std::string_view tail = {});
  /// One record into the open chunk's uncompressed records.
  void chunk_record(std::uint8_t opcode, std::string_view content);
  void flush_chunk();
  void flush_buffer();

  std::string path_;
  McapOptions options_;
  std::unique_ptr<AtomicFileWriter> file_;
  std::unique_ptr<Compressor> compressor_;
  std::string buffer_;
  std::uint64_t offset_ = 0;  ///< Bytes written so far (buffer included).
  std::uint32_t data_crc_ = 0, summary_crc_ = 0;
  bool in_data_section_ = true, in_summary_ = false;
  std::map<std::uint16_t, SchemaRecord> schemas_;
  std::map<std::uint16_t, ChannelRecord> channels_;
  std::set<std::uint16_t> schemas_written_, channels_written_;
  // The open chunk: uncompressed records, times, and per channel (log time, offset) pairs.
  std::string chunk_;
  std::string compressed_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  bool chunk_has_messages_ = false;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_messages_;
  std::vector<ChunkIndexRecord> chunk_indexes_;
  std::vector<MetadataIndexRecord> metadata_indexes_;
  std::uint64_t message_count_ = 0;
  std::uint64_t first_time_ = 0, last_time_ = 0;
  bool closed_ = false;
};

}  // namespace flexid::datasets
