#include "flexid/datasets/mcap.hpp"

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
  kMetadata = 0x0C,
  kStatistics = 0x0B,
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

McapWriter::McapWriter(const std::string& path, bool overwrite, std::string_view library)
    : path_(path), file_(std::make_unique<AtomicFileWriter>(path, overwrite)) {
  buffer_.append(kMagic, sizeof kMagic);
  offset_ = sizeof kMagic;
  std::string h;
  put_string(h, "");  // profile: none of the well-known ones (ros1, ros2, ...)
  put_string(h, library);
  record(kHeader, h);
}

McapWriter::~McapWriter() = default;  // AtomicFileWriter removes an uncommitted temporary

void McapWriter::record(std::uint8_t opcode, std::string_view content) {
  if (closed_) throw std::logic_error(path_ + ": MCAP writer already closed");
  buffer_ += static_cast<char>(opcode);
  put<std::uint64_t>(buffer_, content.size());
  buffer_.append(content);
  offset_ += 9 + content.size();
  if (buffer_.size() >= (1u << 16)) flush_buffer();
}

void McapWriter::flush_buffer() {
  file_->write(buffer_);
  buffer_.clear();
}

std::uint16_t McapWriter::add_schema(std::string_view name, std::string_view encoding,
                                     std::string_view data) {
  const auto id = static_cast<std::uint16_t>(schemas_.size() + 1);
  schemas_[id] = {id, std::string(name), std::string(encoding), std::string(data)};
  record(kSchema, schema_content(id, name, encoding, data));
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
  record(kChannel, channel_content(id, schema_id, topic, message_encoding, metadata));
  channels_.emplace(id, std::move(c));
  return id;
}

void McapWriter::add_metadata(std::string_view name,
                              const std::map<std::string, std::string>& values) {
  std::string c;
  put_string(c, name);
  put_map(c, values);
  record(kMetadata, c);
  ++metadata_count_;
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint64_t log_time_ns,
                               std::uint64_t publish_time_ns, std::string_view data) {
  const auto it = channels_.find(channel_id);
  if (it == channels_.end()) {
    throw std::invalid_argument(path_ + ": MCAP message on channel " + std::to_string(channel_id) +
                                ", which was not added");
  }
  std::string c;
  c.reserve(22 + data.size());
  put<std::uint16_t>(c, channel_id);
  put<std::uint32_t>(c, it->second.sequence++);
  put<std::uint64_t>(c, log_time_ns);
  put<std::uint64_t>(c, publish_time_ns);
  c.append(data);
  record(kMessage, c);
  ++it->second.messages;
  first_time_ = message_count_ == 0 ? log_time_ns : std::min(first_time_, log_time_ns);
  last_time_ = message_count_ == 0 ? log_time_ns : std::max(last_time_, log_time_ns);
  ++message_count_;
}

void McapWriter::close() {
  if (closed_) return;
  std::string end;
  put<std::uint32_t>(end, 0);  // data section CRC: not computed
  record(kDataEnd, end);
  // Summary: the schemas and channels again (an indexed reader needs only this part), then the
  // statistics; each group's offset in the summary offset section.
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
    put<std::uint32_t>(st, metadata_count_);
    put<std::uint32_t>(st, 0);  // chunks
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
  const std::uint64_t offsets_start = offset_;
  for (const Group& g : groups) {
    std::string so;
    put<std::uint8_t>(so, g.opcode);
    put<std::uint64_t>(so, g.start);
    put<std::uint64_t>(so, g.length);
    record(kSummaryOffset, so);
  }
  std::string footer;
  put<std::uint64_t>(footer, summary_start);
  put<std::uint64_t>(footer, offsets_start);
  put<std::uint32_t>(footer, 0);  // summary CRC: not computed
  record(kFooter, footer);
  buffer_.append(kMagic, sizeof kMagic);
  offset_ += sizeof kMagic;
  flush_buffer();
  file_->commit();
  closed_ = true;
}

}  // namespace flexid::datasets
