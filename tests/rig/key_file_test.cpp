#include "flexid/rig/key_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>

#include "rig_test_support.hpp"

namespace flexid::rig {
namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(KeyFile, TextRoundTripsAndIgnoresCommentsAndBlankLines) {
  const protocol::Key k = generate_key();
  EXPECT_EQ(parse_key_text(key_file_text(k), "k"), k);
  protocol::Key expected{};
  for (int i = 0; i < 32; ++i) expected[i] = static_cast<std::uint8_t>(i);
  EXPECT_EQ(parse_key_text("\n# comment\n  flexid-rig-key "
                           "000102030405060708090A0B0C0D0E0F101112131415161718191a1b1c1d1e1f  \r\n",
                           "k"),
            expected);
}

TEST(KeyFile, MalformedTextNamesTheLineAndColumnAndWhatWasExpected) {
  const std::string hex63(63, 'a');
  EXPECT_EQ(message_of([&] { parse_key_text("# x\nflexid-rig-key " + hex63 + "\n", "k.key"); }),
            "k.key:2:79: expected 64 hex digits, found 63");
  EXPECT_EQ(message_of([&] {
              parse_key_text("flexid-rig-key " + std::string(31, 'a') + "g" + std::string(32, 'a'),
                             "k.key");
            }),
            "k.key:1:47: expected a hex digit (0-9, a-f)");
  EXPECT_NE(message_of([] {
              parse_key_text("ssh-rsa AAAA", "k.key");
            }).find("k.key:1:1: expected 'flexid-rig-key"),
            std::string::npos);
  EXPECT_NE(
      message_of([] { parse_key_text("# only comments\n", "k.key"); }).find("no 'flexid-rig-key"),
      std::string::npos);
  const std::string line = "flexid-rig-key " + std::string(64, 'b') + "\n";
  EXPECT_NE(message_of([&] {
              parse_key_text(line + line, "k.key");
            }).find("k.key:2:1: a second key line"),
            std::string::npos);
  EXPECT_NE(message_of([] {
              parse_key_text("flexid-rig-key " + std::string(64, '0'), "k");
            }).find("all zeros"),
            std::string::npos);
}

TEST(KeyFile, KeygenWritesModeSixHundredAndNeverReplacesAFile) {
  const auto dir = test::scratch_dir("keygen");
  const std::string path = dir + "/rig.key";
  const protocol::Key k = write_new_key_file(path);
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(load_key_file(path), k);
  EXPECT_THROW(write_new_key_file(path), std::runtime_error);
  EXPECT_EQ(load_key_file(path), k) << "the existing key was replaced";
  EXPECT_NE(generate_key(), k);
}

TEST(KeyFile, AKeyReadableByOthersOrNotARegularFileIsRefusedWithTheFix) {
  const auto dir = test::scratch_dir("keyperm");
  const std::string path = dir + "/rig.key";
  write_new_key_file(path);
  ::chmod(path.c_str(), 0644);
  const std::string m = message_of([&] { load_key_file(path); });
  EXPECT_NE(m.find("mode 0644"), std::string::npos) << m;
  EXPECT_NE(m.find("chmod 600 " + path), std::string::npos) << m;
  ::chmod(path.c_str(), 0640);
  EXPECT_THROW(load_key_file(path), std::runtime_error);
  EXPECT_NE(message_of([&] { load_key_file(dir); }).find("not a regular file"), std::string::npos);
  EXPECT_NE(message_of([&] { load_key_file(dir + "/missing.key"); }).find("cannot open"),
            std::string::npos);
  std::ofstream(dir + "/big.key") << std::string(5000, '#');
  ::chmod((dir + "/big.key").c_str(), 0600);
  EXPECT_NE(message_of([&] { load_key_file(dir + "/big.key"); }).find("at most 4096 bytes"),
            std::string::npos);
}

}  // namespace
}  // namespace flexid::rig
