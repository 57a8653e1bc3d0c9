// MCAP files read back by a record walker written here from the spec (mcap.dev/spec): magic at
// both ends, every record's opcode and length, chunks decompressed and walked in turn, the
// message indexes and chunk indexes pointing at what they index, the three CRCs, the footer's
// offsets pointing at the summary, and the statistics' counts against what was written.
// (tests/cli validates the rig's recordings with npm @mcap/core as well.)
#include "flexid/datasets/mcap.hpp"

#include <gtest/gtest.h>
#include <zlib.h>
#include <zstd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

struct Record {
  std::uint8_t opcode;
  std::uint64_t offset;
  std::string content;
};

template <typename T>
T get(const std::string& s, std::size_t at) {
  T v = 0;
  for (std::size_t b = 0; b < sizeof(T); ++b) {
    v |= static_cast<T>(static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + b]))
                        << (8 * b));
  }
  return v;
}

std::uint32_t crc_of(std::string_view bytes) {
  return static_cast<std::uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

std::string string_at(const std::string& s, std::size_t& at) {
  const auto n = get<std::uint32_t>(s, at);
  std::string out = s.substr(at + 4, n);
  at += 4 + n;
  return out;
}

// Records of a chunk's uncompressed records (no magic around them).
std::vector<Record> walk_records(const std::string& bytes) {
  std::vector<Record> out;
  std::size_t at = 0;
  while (at + 9 <= bytes.size()) {
    const auto op = static_cast<std::uint8_t>(bytes[at]);
    const auto len = get<std::uint64_t>(bytes, at + 1);
    EXPECT_LE(at + 9 + len, bytes.size()) << "chunk record at " << at << " overruns the chunk";
    out.push_back({op, at, bytes.substr(at + 9, len)});
    at += 9 + len;
  }
  EXPECT_EQ(at, bytes.size()) << "bytes left at the end of a chunk";
  return out;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::vector<Record> walk(const std::string& file) {
  const std::string magic("\x89MCAP0\r\n", 8);
  EXPECT_EQ(file.substr(0, 8), magic);
  EXPECT_EQ(file.substr(file.size() - 8), magic);
  std::vector<Record> out;
  std::size_t at = 8;
  while (at + 9 <= file.size() - 8) {
    const auto op = static_cast<std::uint8_t>(file[at]);
    const auto len = get<std::uint64_t>(file, at + 1);
    EXPECT_LE(at + 9 + len, file.size() - 8) << "record at " << at << " overruns the file";
    out.push_back({op, at, file.substr(at + 9, len)});
    at += 9 + len;
  }
  EXPECT_EQ(at, file.size() - 8) << "bytes left between the last record and the magic";
  return out;
}

struct Written {
  std::string file;
  int messages_a = 0, messages_b = 0;
};

// Two channels on one schema, a third with none; messages of growing size so chunks end at
// different message counts.
Written write_sample(const std::string& path, const McapOptions& options) {
  Written w;
  McapWriter m(path, false, "flexid test", options);
  const auto schema = m.add_schema("flexid.RigSignals", "jsonschema", "{\"type\":\"object\"}");
  const auto a = m.add_channel(schema, "/rig/signals", "json");
  const auto b = m.add_channel(schema, "/rig/status", "json", {{"k", "v"}});
  m.add_channel(0, "/rig/unused", "json");
  m.add_metadata("flexid.run", {{"log", "run.csv"}});
  for (int i = 0; i < 200; ++i) {
    m.write_message(a, 1000 + i, 1000 + i, "{\"t\":" + std::to_string(i) + "}");
    ++w.messages_a;
    if (i % 10 == 0) {
      m.write_message(b, 1000 + i, 1000 + i, std::string(static_cast<std::size_t>(i), 'x'));
      ++w.messages_b;
    }
  }
  EXPECT_THROW(m.write_message(9, 0, 0, "{}"), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(path));  // nothing visible before close()
  m.close();
  w.file = read_file(path);
  return w;
}

std::string decompress(const std::string& compression, const std::string& records,
                       std::uint64_t size) {
  if (compression.empty()) return records;
  EXPECT_EQ(compression, "zstd");
  std::string out(size, '\0');
  const std::size_t n = ZSTD_decompress(out.data(), out.size(), records.data(), records.size());
  EXPECT_FALSE(ZSTD_isError(n)) << ZSTD_getErrorName(n);
  EXPECT_EQ(n, size);
  return out;
}

void check_file(const Written& w, bool compressed, std::uint32_t min_chunks) {
  const std::string& file = w.file;
  const std::vector<Record> records = walk(file);
  ASSERT_FALSE(records.empty());
  EXPECT_EQ(records.front().opcode, 0x01);  // header
  EXPECT_EQ(records.back().opcode, 0x02);   // footer
  std::map<std::uint64_t, const Record*> by_offset;
  for (const Record& r : records) by_offset[r.offset] = &r;

  // The data section: chunks, each followed by the message indexes of its channels.
  std::uint64_t data_end = 0;
  std::map<std::uint16_t, int> messages;
  std::map<std::uint16_t, std::uint32_t> next_sequence;
  std::set<std::uint16_t> channels_seen, schemas_seen;
  std::uint32_t chunks = 0;
  for (std::size_t k = 0; k < records.size() && data_end == 0; ++k) {
    const Record& r = records[k];
    EXPECT_NE(r.opcode, 0x05) << "a message outside any chunk";
    if (r.opcode == 0x0F) data_end = r.offset;
    if (r.opcode != 0x06) continue;
    ++chunks;
    std::size_t at = 0;
    const auto start = get<std::uint64_t>(r.content, 0);
    const auto end = get<std::uint64_t>(r.content, 8);
    const auto size = get<std::uint64_t>(r.content, 16);
    const auto crc = get<std::uint32_t>(r.content, 24);
    at = 28;
    const std::string compression = string_at(r.content, at);
    EXPECT_EQ(compression, compressed ? "zstd" : "");
    const auto stored = get<std::uint64_t>(r.content, at);
    ASSERT_EQ(at + 8 + stored, r.content.size());
    const std::string inner = decompress(compression, r.content.substr(at + 8), size);
    EXPECT_EQ(crc, crc_of(inner)) << "chunk CRC";
    std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> in_chunk;
    for (const Record& c : walk_records(inner)) {
      if (c.opcode == 0x03) schemas_seen.insert(get<std::uint16_t>(c.content, 0));
      if (c.opcode == 0x04) {
        const auto schema = get<std::uint16_t>(c.content, 2);
        EXPECT_TRUE(schema == 0 || schemas_seen.count(schema)) << "channel before its schema";
        channels_seen.insert(get<std::uint16_t>(c.content, 0));
      }
      if (c.opcode != 0x05) continue;
      const auto channel = get<std::uint16_t>(c.content, 0);
      EXPECT_TRUE(channels_seen.count(channel)) << "message before its channel";
      EXPECT_EQ(get<std::uint32_t>(c.content, 2), next_sequence[channel]++);
      const auto t = get<std::uint64_t>(c.content, 6);
      EXPECT_GE(t, start);
      EXPECT_LE(t, end);
      in_chunk[channel].emplace_back(t, c.offset);
      ++messages[channel];
    }
    // The message indexes right after the chunk list exactly its messages, per channel.
    std::size_t j = k + 1;
    for (; j < records.size() && records[j].opcode == 0x07; ++j) {
      const std::string& m = records[j].content;
      const auto channel = get<std::uint16_t>(m, 0);
      const auto bytes = get<std::uint32_t>(m, 2);
      ASSERT_EQ(6 + bytes, m.size());
      std::vector<std::pair<std::uint64_t, std::uint64_t>> entries;
      for (std::size_t e = 6; e < m.size(); e += 16) {
        entries.emplace_back(get<std::uint64_t>(m, e), get<std::uint64_t>(m, e + 8));
      }
      EXPECT_EQ(entries, in_chunk[channel]) << "message index of channel " << channel;
      in_chunk.erase(channel);
    }
    EXPECT_TRUE(in_chunk.empty()) << "a channel of the chunk has no message index";
  }
  ASSERT_GT(data_end, 0u);
  EXPECT_GE(chunks, min_chunks);
  EXPECT_EQ(messages[0], w.messages_a);
  EXPECT_EQ(messages[1], w.messages_b);
  EXPECT_EQ(channels_seen, (std::set<std::uint16_t>{0, 1}));  // the unused one only in summary
  // Data section CRC: every byte before the data end record, the magic included.
  EXPECT_EQ(get<std::uint32_t>(by_offset.at(data_end)->content, 0),
            crc_of(std::string_view(file).substr(0, data_end)));

  // Footer: summary start is the first record after data end; the summary CRC covers the
  // summary, its offsets and the footer up to the CRC field.
  const Record& footer_record = records.back();
  const std::string& footer = footer_record.content;
  const auto summary_start = get<std::uint64_t>(footer, 0);
  const auto offsets_start = get<std::uint64_t>(footer, 8);
  EXPECT_EQ(summary_start, data_end + 9 + 4);
  EXPECT_EQ(get<std::uint32_t>(footer, 16),
            crc_of(std::string_view(file).substr(summary_start,
                                                 footer_record.offset + 9 + 16 - summary_start)));
  std::set<std::uint8_t> groups;
  for (const Record& r : records) {
    if (r.offset < offsets_start || r.opcode != 0x0E) continue;
    const auto group_op = static_cast<std::uint8_t>(r.content[0]);
    const auto start = get<std::uint64_t>(r.content, 1);
    const auto length = get<std::uint64_t>(r.content, 9);
    groups.insert(group_op);
    std::uint64_t covered = 0;
    for (const Record& g : records) {
      if (g.offset >= start && g.offset < start + length) {
        EXPECT_EQ(g.opcode, group_op);
        covered += 9 + g.content.size();
      }
    }
    EXPECT_EQ(covered, length);
  }
  EXPECT_EQ(groups, (std::set<std::uint8_t>{0x03, 0x04, 0x08, 0x0B, 0x0D}));
  std::uint32_t indexed_chunks = 0;
  for (const Record& g : records) {
    if (g.offset < summary_start) continue;
    if (g.opcode == 0x0B) {
      EXPECT_EQ(get<std::uint64_t>(g.content, 0),
                static_cast<std::uint64_t>(w.messages_a + w.messages_b));
      EXPECT_EQ(get<std::uint16_t>(g.content, 8), 1u);       // schemas
      EXPECT_EQ(get<std::uint32_t>(g.content, 10), 3u);      // channels
      EXPECT_EQ(get<std::uint32_t>(g.content, 18), 1u);      // metadata
      EXPECT_EQ(get<std::uint32_t>(g.content, 22), chunks);  // chunks
      EXPECT_EQ(get<std::uint64_t>(g.content, 26), 1000u);   // first message time
      EXPECT_EQ(get<std::uint64_t>(g.content, 34), 1199u);   // last
    }
    if (g.opcode == 0x08) {
      // A chunk index names a chunk record of that length, and message index records of
      // their channels that together span message_index_length bytes.
      ++indexed_chunks;
      const auto offset = get<std::uint64_t>(g.content, 16);
      const auto length = get<std::uint64_t>(g.content, 24);
      ASSERT_TRUE(by_offset.count(offset));
      const Record& chunk = *by_offset.at(offset);
      EXPECT_EQ(chunk.opcode, 0x06);
      EXPECT_EQ(9 + chunk.content.size(), length);
      EXPECT_EQ(get<std::uint64_t>(g.content, 0), get<std::uint64_t>(chunk.content, 0));
      EXPECT_EQ(get<std::uint64_t>(g.content, 8), get<std::uint64_t>(chunk.content, 8));
      const auto map_bytes = get<std::uint32_t>(g.content, 32);
      std::uint64_t index_bytes = 0;
      for (std::size_t e = 36; e < 36 + map_bytes; e += 10) {
        const auto channel = get<std::uint16_t>(g.content, e);
        const auto where = get<std::uint64_t>(g.content, e + 2);
        ASSERT_TRUE(by_offset.count(where));
        EXPECT_EQ(by_offset.at(where)->opcode, 0x07);
        EXPECT_EQ(get<std::uint16_t>(by_offset.at(where)->content, 0), channel);
        index_bytes += 9 + by_offset.at(where)->content.size();
      }
      std::size_t at = 36 + map_bytes;
      EXPECT_EQ(get<std::uint64_t>(g.content, at), index_bytes);
      at += 8;
      EXPECT_EQ(string_at(g.content, at), compressed ? "zstd" : "");
      // Compressed size: the chunk's record less its 9-byte prefix and 40 + |compression|
      // bytes of fields (three times, the CRC, the string's length, the records' length).
      EXPECT_EQ(get<std::uint64_t>(g.content, at), length - 9 - 40 - (compressed ? 4 : 0));
      EXPECT_EQ(get<std::uint64_t>(g.content, at + 8), get<std::uint64_t>(chunk.content, 16));
    }
    if (g.opcode == 0x0D) {
      const Record& meta = *by_offset.at(get<std::uint64_t>(g.content, 0));
      EXPECT_EQ(meta.opcode, 0x0C);
      EXPECT_EQ(9 + meta.content.size(), get<std::uint64_t>(g.content, 8));
      std::size_t at = 16;
      EXPECT_EQ(string_at(g.content, at), "flexid.run");
    }
  }
  EXPECT_EQ(indexed_chunks, chunks);
}

TEST(McapWriter, WritesZstdChunksIndexedFromTheSummaryWithEveryCrc) {
  flexid::test::TempDir dir;
  McapOptions options;
  options.chunk_size_bytes = 512;  // several chunks from 220 messages
  const Written w = write_sample(dir.file("run.mcap"), options);
  check_file(w, true, 5);
}

TEST(McapWriter, WritesUncompressedChunksOnRequest) {
  flexid::test::TempDir dir;
  McapOptions options;
  options.compression = McapCompression::kNone;
  options.chunk_size_bytes = 512;
  check_file(write_sample(dir.file("run.mcap"), options), false, 5);
}

TEST(McapWriter, ADefaultChunkHoldsAShortRunWhole) {
  flexid::test::TempDir dir;
  const Written w = write_sample(dir.file("run.mcap"), McapOptions{});
  check_file(w, true, 1);
  // Compressed JSON: the file is smaller than its messages' payloads alone would be raw.
  std::size_t payload = 0;
  for (int i = 0; i < 200; ++i) payload += 6 + std::to_string(i).size();
  for (int i = 0; i < 200; i += 10) payload += static_cast<std::size_t>(i);
  EXPECT_LT(w.file.size(), payload + 22 * 220);
}

TEST(McapWriter, RefusesOptionsItCannotHonourSayingWhatWasExpected) {
  flexid::test::TempDir dir;
  McapOptions zero_chunk;
  zero_chunk.chunk_size_bytes = 0;
  try {
    McapWriter(dir.file("a.mcap"), false, "t", zero_chunk);
    ADD_FAILURE() << "a zero chunk size was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("chunk_size_bytes must be positive"), std::string::npos);
  }
  McapOptions level;
  level.zstd_level = 0;
  try {
    McapWriter(dir.file("b.mcap"), false, "t", level);
    ADD_FAILURE() << "zstd level 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zstd_level 0: expected 1 to"), std::string::npos);
  }
  EXPECT_EQ(parse_mcap_compression("none"), McapCompression::kNone);
  EXPECT_EQ(parse_mcap_compression("zstd"), McapCompression::kZstd);
  try {
    parse_mcap_compression("lz4");
    ADD_FAILURE() << "lz4 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "MCAP compression 'lz4': expected zstd or none");
  }
}

TEST(McapWriter, NeverReplacesAnExistingFileWithoutOverwrite) {
  flexid::test::TempDir dir;
  const std::string path = dir.file("keep.mcap");
  std::ofstream(path) << "recorded";
  EXPECT_THROW(McapWriter(path, false, "t"), std::runtime_error);
  std::ifstream f(path);
  std::string content;
  std::getline(f, content);
  EXPECT_EQ(content, "recorded");
}

}  // namespace
}  // namespace flexid::datasets
