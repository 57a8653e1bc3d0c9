#include "flexid/datasets/mcap.hpp"

#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <vector>

namespace flexid::datasets {
namespace {

constexpr char kMagic[] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian fields and the spec's length-prefixed strings, byte arrays and maps.
template <typename T>
void put(std::string& out, T v) {
  for (std::size_t b = 0; b < sizeof(T); ++b) {
    out += static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * b)) & 0xff);
  }
}
void put_string(std::string& out, std::string_view s) {
  put<std::uint32_t>(out, static_cast<std::uint32_t>(s.size()));
  out.append(s);
}
void put_map(std::string& out, const std::map<std::string, std::string>& m) {
  std::string body;
  for (const auto& [k, v] : m) {
    put_string(body, k);
    put_string(body, v);
  }
  put_string(out, body);
}

// The spec's CRC-32 (zlib's: polynomial 0xEDB88320, initial and final xor 0xFFFFFFFF), in
// pieces: crc_update(crc_update(0, a), b) is the CRC of a followed by b.
std::uint32_t crc_update(std::uint32_t crc, std::string_view bytes) {
  while (!bytes.empty()) {
    const auto n = static_cast<uInt>(std::min<std::size_t>(bytes.size(), 1u << 30));
    crc = static_cast<std::uint32_t>(crc32(crc, reinterpret_cast<const Bytef*>(bytes.data()), n));
    bytes.remove_prefix(n);
  }
  return crc;
}

void put_record(std::string& out, std::uint8_t opcode, std::string_view content) {
  out += static_cast<char>(opcode);
  put<std::uint64_t>(out, content.size());
  out.append(content);
}

std::string schema_content(std::uint16_t id, std::string_view name, std::string_view encoding,
                           std::string_view data) {
  std::string c;
  put<std::uint16_t>(c, id);
  put_string(c, name);
  put_string(c, encoding);
  put_string(c, data);
  return c;
}

}  // namespace

McapCompression parse_mcap_compression(std::string_view name) {
  if (name == "zstd") return McapCompression::kZstd;
  if (name == "none") return McapCompression::kNone;
  throw std::invalid_argument("MCAP compression '" + std::string(name) +
                              "': expected zstd or none");
}

struct McapWriter::Compressor {
  ZSTD_CCtx* context = ZSTD_createCCtx();
  Compressor() {
    if (context == nullptr) throw std::bad_alloc();
  }
  ~Compressor() { ZSTD_freeCCtx(context); }
  Compressor(const Compressor&) = delete;
  Compressor& operator=(const Compressor&) = delete;
};

McapWriter::McapWriter(const std::string& path, bool overwrite, std::string_view library,
                       McapOptions options)
    : path_(path), options_(options), file_(std::make_unique<AtomicFileWriter>(path, overwrite)) {
  if (options_.chunk_size_bytes == 0) {
    throw std::invalid_argument(path_ + ": MCAP chunk_size_bytes must be positive");
  }
  if (options_.compression == McapCompression::kZstd) {
    if (options_.zstd_level < 1 || options_.zstd_level > ZSTD_maxCLevel()) {
      throw std::invalid_argument(path_ + ": MCAP zstd_level " +
                                  std::to_string(options_.zstd_level) + ": expected 1 to " +
                                  std::to_string(ZSTD_maxCLevel()));
    }
    compressor_ = std::make_unique<Compressor>();
  }
  buffer_.append(kMagic, sizeof kMagic);
  data_crc_ = crc_update(0, std::string_view(kMagic, sizeof kMagic));
  offset_ = sizeof kMagic;
  std::string h;
  put_string(h, "");  // profile: none of the well-known ones (ros1, ros2, ...)
  put_string(h, library);
  record(kHeader, h);
}

McapWriter::~McapWriter() = default;  // AtomicFileWriter removes an uncommitted temporary

void McapWriter::record(std::uint8_t opcode, std::string_view content, std::string_view tail) {
  if (closed_) throw std::logic_error(path_ + ": MCAP writer already closed");
  const std::size_t at = buffer_.size();
  buffer_ += static_cast<char>(opcode);
  put<std::uint64_t>(buffer_, content.size() + tail.size());
  buffer_.append(content);
  buffer_.append(tail);
  const std::string_view written = std::string_view(buffer_).substr(at);
  if (in_data_section_) data_crc_ = crc_update(data_crc_, written);
  if (in_summary_) summary_crc_ = crc_update(summary_crc_, written);
  offset_ += 9 + content.size() + tail.size();
  if (buffer_.size() >= (1u << 16)) flush_buffer();
}

void McapWriter::chunk_record(std::uint8_t opcode, std::string_view content) {
  if (closed_) throw std::logic_error(path_ + ": MCAP writer already closed");
  put_record(chunk_, opcode, content);
}

void McapWriter::flush_buffer() {
  file_->write(buffer_);
  buffer_.clear();
}

void McapWriter::flush_chunk() {
  if (!chunk_has_messages_) return;
  std::string_view records = chunk_;
  std::string compression;
  if (options_.compression == McapCompression::kZstd) {
    compressed_.resize(ZSTD_compressBound(chunk_.size()));
    const std::size_t n =
        ZSTD_compressCCtx(compressor_->context, compressed_.data(), compressed_.size(),
                          chunk_.data(), chunk_.size(), options_.zstd_level);
    if (ZSTD_isError(n)) {
      throw std::runtime_error(path_ + ": MCAP chunk compression failed: " + ZSTD_getErrorName(n));
    }
    compressed_.resize(n);
    records = compressed_;
    compression = "zstd";
  }
  std::string c;  // the fields before the records, which follow as the record's tail
  put<std::uint64_t>(c, chunk_start_);
  put<std::uint64_t>(c, chunk_end_);
  put<std::uint64_t>(c, chunk_.size());
  put<std::uint32_t>(c, crc_update(0, chunk_));
  put_string(c, compression);
  put<std::uint64_t>(c, records.size());
  ChunkIndexRecord index{chunk_start_, chunk_end_, offset_,        9 + c.size() + records.size(),
                         {},           0,          records.size(), chunk_.size()};
  record(kChunk, c, records);
  // Each channel's (log time, offset in the uncompressed records) pairs, right after the chunk.
  const std::uint64_t indexes_start = offset_;
  for (const auto& [channel, entries] : chunk_messages_) {
    if (entries.empty()) continue;
    index.message_index_offsets[channel] = offset_;
    std::string m;
    put<std::uint16_t>(m, channel);
    put<std::uint32_t>(m, static_cast<std::uint32_t>(16 * entries.size()));
    for (const auto& [time, at] : entries) {
      put<std::uint64_t>(m, time);
      put<std::uint64_t>(m, at);
    }
    record(kMessageIndex, m);
  }
  index.message_index_length = offset_ - indexes_start;
  chunk_indexes_.push_back(std::move(index));
  // The buffers keep their capacity for the next chunk.
  chunk_.clear();
  for (auto& [channel, entries] : chunk_messages_) entries.clear();
  chunk_has_messages_ = false;
}

std::uint16_t McapWriter::add_schema(std::string_view name, std::string_view encoding,
                                     std::string_view data) {
  const auto id = static_cast<std::uint16_t>(schemas_.size() + 1);
  schemas_[id] = {id, std::string(name), std::string(encoding), std::string(data)};
  return id;
}

namespace {
std::string channel_content(std::uint16_t id, std::uint16_t schema_id, std::string_view topic,
                            std::string_view encoding,
                            const std::map<std::string, std::string>& metadata) {
  std::string c;
  put<std::uint16_t>(c, id);
  put<std::uint16_t>(c, schema_id);
  put_string(c, topic);
  put_string(c, encoding);
  put_map(c, metadata);
  return c;
}
}  // namespace

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, std::string_view topic,
                                      std::string_view message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  if (schema_id != 0 && !schemas_.count(schema_id)) {
    throw std::invalid_argument(path_ + ": MCAP channel " + std::string(topic) + " names schema " +
                                std::to_string(schema_id) + ", which was not added");
  }
  const auto id = static_cast<std::uint16_t>(channels_.size());
  ChannelRecord c;
  c.id = id;
  c.schema_id = schema_id;
  c.topic = topic;
  c.encoding = message_encoding;
  c.metadata = metadata;
  channels_.emplace(id, std::move(c));
  return id;
}

void McapWriter::add_metadata(std::string_view name,
                              const std::map<std::string, std::string>& values) {
  std::string c;
  put_string(c, name);
  put_map(c, values);
  metadata_indexes_.push_back({offset_, 9 + c.size(), std::string(name)});
  record(kMetadata, c);
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint64_t log_time_ns,
                               std::uint64_t publish_time_ns, std::string_view data) {
  const auto it = channels_.find(channel_id);
  if (it == channels_.end()) {
    throw std::invalid_argument(path_ + ": MCAP message on channel " + std::to_string(channel_id) +
                                ", which was not added");
  }
  ChannelRecord& ch = it->second;
  if (!channels_written_.count(channel_id)) {
    if (ch.schema_id != 0 && !schemas_written_.count(ch.schema_id)) {
      const SchemaRecord& s = schemas_.at(ch.schema_id);
      chunk_record(kSchema, schema_content(s.id, s.name, s.encoding, s.data));
      schemas_written_.insert(ch.schema_id);
    }
    chunk_record(kChannel,
                 channel_content(ch.id, ch.schema_id, ch.topic, ch.encoding, ch.metadata));
    channels_written_.insert(channel_id);
  }
  chunk_messages_[channel_id].emplace_back(log_time_ns, chunk_.size());
  chunk_ += static_cast<char>(kMessage);
  put<std::uint64_t>(chunk_, 22 + data.size());
  put<std::uint16_t>(chunk_, channel_id);
  put<std::uint32_t>(chunk_, ch.sequence++);
  put<std::uint64_t>(chunk_, log_time_ns);
  put<std::uint64_t>(chunk_, publish_time_ns);
  chunk_.append(data);
  ++ch.messages;
  chunk_start_ = chunk_has_messages_ ? std::min(chunk_start_, log_time_ns) : log_time_ns;
  chunk_end_ = chunk_has_messages_ ? std::max(chunk_end_, log_time_ns) : log_time_ns;
  chunk_has_messages_ = true;
  first_time_ = message_count_ == 0 ? log_time_ns : std::min(first_time_, log_time_ns);
  last_time_ = message_count_ == 0 ? log_time_ns : std::max(last_time_, log_time_ns);
  ++message_count_;
  if (chunk_.size() >= options_.chunk_size_bytes) flush_chunk();
}

void McapWriter::close() {
  if (closed_) return;
  flush_chunk();
  in_data_section_ = false;
  std::string end;
  put<std::uint32_t>(end, data_crc_);  // of every byte before this record, magic included
  record(kDataEnd, end);
  in_summary_ = true;
  // Summary: the schemas and channels again (an indexed reader needs only this part), the
  // statistics, the chunk and metadata indexes; each group's offset in the summary offset
  // section. The summary CRC covers all of it and the footer up to the CRC field.
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  const std::uint64_t summary_start = offset_;
  if (!schemas_.empty()) {
    const std::uint64_t at = offset_;
    for (const auto& [id, s] : schemas_)
      record(kSchema, schema_content(id, s.name, s.encoding, s.data));
    groups.push_back({kSchema, at, offset_ - at});
  }
  if (!channels_.empty()) {
    const std::uint64_t at = offset_;
    for (const auto& [id, c] : channels_) {
      record(kChannel, channel_content(id, c.schema_id, c.topic, c.encoding, c.metadata));
    }
    groups.push_back({kChannel, at, offset_ - at});
  }
  {
    const std::uint64_t at = offset_;
    std::string st;
    put<std::uint64_t>(st, message_count_);
    put<std::uint16_t>(st, static_cast<std::uint16_t>(schemas_.size()));
    put<std::uint32_t>(st, static_cast<std::uint32_t>(channels_.size()));
    put<std::uint32_t>(st, 0);  // attachments
    put<std::uint32_t>(st, static_cast<std::uint32_t>(metadata_indexes_.size()));
    put<std::uint32_t>(st, static_cast<std::uint32_t>(chunk_indexes_.size()));
    put<std::uint64_t>(st, first_time_);
    put<std::uint64_t>(st, last_time_);
    std::string counts;
    for (const auto& [id, c] : channels_) {
      put<std::uint16_t>(counts, id);
      put<std::uint64_t>(counts, c.messages);
    }
    put_string(st, counts);
    record(kStatistics, st);
    groups.push_back({kStatistics, at, offset_ - at});
  }
  if (!chunk_indexes_.empty()) {
    const std::uint64_t at = offset_;
    for (const ChunkIndexRecord& ci : chunk_indexes_) {
      std::string c;
      put<std::uint64_t>(c, ci.start_time);
      put<std::uint64_t>(c, ci.end_time);
      put<std::uint64_t>(c, ci.offset);
      put<std::uint64_t>(c, ci.length);
      put<std::uint32_t>(c, static_cast<std::uint32_t>(10 * ci.message_index_offsets.size()));
      for (const auto& [channel, where] : ci.message_index_offsets) {
        put<std::uint16_t>(c, channel);
        put<std::uint64_t>(c, where);
      }
      put<std::uint64_t>(c, ci.message_index_length);
      put_string(c, options_.compression == McapCompression::kZstd ? "zstd" : "");
      put<std::uint64_t>(c, ci.compressed_size);
      put<std::uint64_t>(c, ci.uncompressed_size);
      record(kChunkIndex, c);
    }
    groups.push_back({kChunkIndex, at, offset_ - at});
  }
  if (!metadata_indexes_.empty()) {
    const std::uint64_t at = offset_;
    for (const MetadataIndexRecord& mi : metadata_indexes_) {
      std::string c;
      put<std::uint64_t>(c, mi.offset);
      put<std::uint64_t>(c, mi.length);
      put_string(c, mi.name);
      record(kMetadataIndex, c);
    }
    groups.push_back({kMetadataIndex, at, offset_ - at});
  }
  const std::uint64_t offsets_start = offset_;
  for (const Group& g : groups) {
    std::string so;
    put<std::uint8_t>(so, g.opcode);
    put<std::uint64_t>(so, g.start);
    put<std::uint64_t>(so, g.length);
    record(kSummaryOffset, so);
  }
  in_summary_ = false;
  std::string footer;
  put<std::uint64_t>(footer, summary_start);
  put<std::uint64_t>(footer, offsets_start);
  std::string prefix;
  prefix += static_cast<char>(kFooter);
  put<std::uint64_t>(prefix, 20);
  prefix += footer;
  put<std::uint32_t>(footer, crc_update(summary_crc_, prefix));
  record(kFooter, footer);
  buffer_.append(kMagic, sizeof kMagic);
  offset_ += sizeof kMagic;
  flush_buffer();
  file_->commit();
  closed_ = true;
}

}  // namespace flexid::datasets
