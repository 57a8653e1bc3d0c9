// MCAP files read back by a record walker written here from the spec (mcap.dev/spec): magic at
// both ends, every record's opcode and length, the footer's offsets pointing at the summary,
// and the statistics' counts against what was written. (tests/cli validates the rig's
// recordings with npm @mcap/core as well.)
#include "flexid/datasets/mcap.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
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

TEST(McapWriter, WritesRecordsASummaryAndAFooterThatPointsAtIt) {
  flexid::test::TempDir dir;
  const std::string path = dir.file("run.mcap");
  {
    McapWriter w(path, false, "flexid test");
    const auto schema = w.add_schema("flexid.RigSignals", "jsonschema", "{\"type\":\"object\"}");
    const auto a = w.add_channel(schema, "/rig/signals", "json");
    const auto b = w.add_channel(schema, "/rig/status", "json", {{"k", "v"}});
    w.add_metadata("flexid.run", {{"log", "run.csv"}});
    for (int i = 0; i < 5; ++i) w.write_message(a, 1000 + i, 1000 + i, "{\"t\":1}");
    w.write_message(b, 2000, 2000, "{}");
    EXPECT_THROW(w.write_message(9, 0, 0, "{}"), std::invalid_argument);
    EXPECT_FALSE(std::filesystem::exists(path));  // nothing visible before close()
    w.close();
  }
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string file = ss.str();
  const std::vector<Record> records = walk(file);
  ASSERT_FALSE(records.empty());
  EXPECT_EQ(records.front().opcode, 0x01);  // header
  EXPECT_EQ(records.back().opcode, 0x02);   // footer
  int messages = 0;
  std::uint64_t data_end = 0;
  for (const Record& r : records) {
    if (r.opcode == 0x05 && data_end == 0) ++messages;
    if (r.opcode == 0x0F) data_end = r.offset;
  }
  EXPECT_EQ(messages, 6);
  ASSERT_GT(data_end, 0u);
  // Footer: summary start is the first record after data end; the summary offsets each name a
  // group of records with that opcode.
  const std::string& footer = records.back().content;
  const auto summary_start = get<std::uint64_t>(footer, 0);
  const auto offsets_start = get<std::uint64_t>(footer, 8);
  EXPECT_EQ(summary_start, data_end + 9 + 4);
  bool saw_statistics = false;
  for (const Record& r : records) {
    if (r.offset < offsets_start || r.opcode != 0x0E) continue;
    const auto group_op = static_cast<std::uint8_t>(r.content[0]);
    const auto start = get<std::uint64_t>(r.content, 1);
    const auto length = get<std::uint64_t>(r.content, 9);
    std::uint64_t covered = 0;
    for (const Record& g : records) {
      if (g.offset >= start && g.offset < start + length) {
        EXPECT_EQ(g.opcode, group_op);
        covered += 9 + g.content.size();
      }
    }
    EXPECT_EQ(covered, length);
    if (group_op == 0x0B) {
      saw_statistics = true;
      for (const Record& g : records) {
        if (g.offset != start) continue;
        EXPECT_EQ(get<std::uint64_t>(g.content, 0), 6u);      // messages
        EXPECT_EQ(get<std::uint16_t>(g.content, 8), 1u);      // schemas
        EXPECT_EQ(get<std::uint32_t>(g.content, 10), 2u);     // channels
        EXPECT_EQ(get<std::uint32_t>(g.content, 18), 1u);     // metadata
        EXPECT_EQ(get<std::uint64_t>(g.content, 26), 1000u);  // first message time
        EXPECT_EQ(get<std::uint64_t>(g.content, 34), 2000u);  // last
      }
    }
  }
  EXPECT_TRUE(saw_statistics);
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
