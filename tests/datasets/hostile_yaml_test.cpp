// Hostile YAML (issue 15): inputs that hung, crashed or exhausted memory in OpenCV's YAML
// parser. Each is parsed in a child process with a 5 s limit, so a regression fails the test
// instead of hanging the suite; each must end in a located std::invalid_argument.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <thread>

#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/yaml_io.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

struct Outcome {
  bool finished = false;  // within the time limit
  bool crashed = false;   // killed by a signal
  std::string message;    // what the parser threw ("" : accepted)
};

// Runs f in a forked child, which writes the exception message to a pipe.
Outcome in_child(const std::function<void()>& f, double limit_s = 5.0) {
  int fds[2];
  if (pipe(fds) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    std::string m;
    try {
      f();
    } catch (const std::exception& e) {
      m = e.what();
      if (m.empty()) m = "(empty message)";
    }
    (void)!write(fds[1], m.data(), m.size());
    _exit(0);
  }
  close(fds[1]);
  Outcome o;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
  int status = 0;
  while (std::chrono::steady_clock::now() < end) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      o.finished = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!o.finished) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
  }
  o.crashed = o.finished && WIFSIGNALED(status);
  char buf[4096];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0)
    o.message.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  return o;
}

Outcome parse_text(const std::string& text) {
  return in_child([text] { YamlReader::parse(text, "hostile.yaml"); });
}

TEST(HostileYaml, TheThirtyFiveByteInputThatHungOpenCvIsALocatedSyntaxError) {
  const Outcome o = parse_text("---\n - -3.52501\nb:\n   - 0.\n96.86-\n4");
  ASSERT_TRUE(o.finished) << "the parser hangs";
  EXPECT_FALSE(o.crashed);
  EXPECT_NE(o.message.find("hostile.yaml:3:1: not a valid YAML document"), std::string::npos)
      << o.message;
}

TEST(HostileYaml, AKeyWithoutASpaceIsNotAMapAndDoesNotHang) {
  const Outcome o = parse_text("elements:0\n");
  ASSERT_TRUE(o.finished);
  EXPECT_NE(
      o.message.find("expected a YAML map of keys at top level, got text 'elements:0' (line 1)"),
      std::string::npos)
      << o.message;
}

TEST(HostileYaml, NestingThirtyFiveThousandDeepIsRefusedNotAStackOverflow) {
  for (const std::string& open : {std::string("["), std::string("- ")}) {
    std::string deep = "a: ";
    for (int i = 0; i < 35000; ++i) deep += open;
    const Outcome o = parse_text(deep);
    ASSERT_TRUE(o.finished);
    EXPECT_FALSE(o.crashed) << "crashed on nesting '" << open << "'";
    EXPECT_TRUE(o.message.find("nested deeper than 64 levels") != std::string::npos ||
                o.message.find("not a valid YAML document") != std::string::npos)
        << o.message;
  }
  std::string ok = "a: ";
  for (int i = 0; i < 60; ++i) ok += "[";
  for (int i = 0; i < 60; ++i) ok += "]";
  EXPECT_TRUE(parse_text(ok).message.empty()) << "60 levels are allowed";
}

TEST(HostileYaml, MatrixSizesAreCheckedAgainstTheDataBeforeAnythingIsAllocated) {
  // "cols: \xff" made cv::Mat::create ask for 103 GB; here it is not even UTF-8.
  Outcome o = in_child([] {
    YamlReader::parse("A: !!opencv-matrix\n  rows: 1\n  cols: \xff\n  dt: d\n  data: [1]\n",
                      "m.yaml")
        .matrix("A");
  });
  ASSERT_TRUE(o.finished);
  EXPECT_NE(o.message.find("m.yaml:3:9: not a valid YAML document: invalid leading UTF-8 octet"),
            std::string::npos)
      << o.message;
  o = in_child([] {
    YamlReader::parse(
        "A: !!opencv-matrix\n  rows: 100000\n  cols: 1000000\n  dt: d\n  data: [1, 2]\n", "m.yaml")
        .matrix("A");
  });
  ASSERT_TRUE(o.finished);
  EXPECT_NE(o.message.find("m.yaml: A: malformed matrix: rows 100000 x cols 1000000"),
            std::string::npos)
      << o.message;
  o = in_child([] {
    YamlReader::parse(
        "A: !!opencv-matrix\n  rows: 4294967296\n  cols: 4294967296\n  dt: d\n  data: []\n",
        "m.yaml")
        .matrix("A");
  });
  ASSERT_TRUE(o.finished);
  EXPECT_FALSE(o.message.empty());
  // The well-formed case still reads (row-major).
  const Eigen::MatrixXd m =
      YamlReader::parse("A: !!opencv-matrix\n  rows: 2\n  cols: 2\n  dt: d\n  data: [1, 2, 3, 4]\n")
          .matrix("A");
  EXPECT_EQ(m(0, 1), 2.0);
  EXPECT_EQ(m(1, 0), 3.0);
}

TEST(HostileYaml, AliasesDuplicateKeysAndSecondDocumentsAreRefusedWithTheirLine) {
  Outcome o = parse_text("a: &x [1, 2]\nb: [*x, *x, *x, *x]\n");
  EXPECT_NE(o.message.find("hostile.yaml:2:5: YAML aliases"), std::string::npos) << o.message;
  o = parse_text("a: 1\nb: 2\na: 3\n");
  EXPECT_NE(o.message.find("hostile.yaml:3:1: duplicate key 'a'"), std::string::npos) << o.message;
  o = parse_text("a: 1\n---\nb: 2\n");
  EXPECT_NE(o.message.find("a second YAML document"), std::string::npos) << o.message;
  o = parse_text("a:\n  - 1\n  - [2\n");
  EXPECT_NE(o.message.find("hostile.yaml:"), std::string::npos) << o.message;
}

TEST(HostileYaml, AnEndlessFileStopsAtTheSizeLimit) {
  // /dev/zero grew without bound; it is read in pieces and refused at 64 MiB.
  const Outcome o = in_child([] { YamlReader::open("/dev/zero"); }, 10.0);
  ASSERT_TRUE(o.finished);
  EXPECT_NE(o.message.find("/dev/zero: larger than 64 MiB"), std::string::npos) << o.message;
  const Outcome p = in_child([] { load_params("/dev/zero"); }, 10.0);
  ASSERT_TRUE(p.finished);
  EXPECT_NE(p.message.find("larger than 64 MiB"), std::string::npos) << p.message;
}

TEST(HostileYaml, NumbersAndTextKeepTheirYamlMeaning) {
  const YamlReader r = YamlReader::parse(
      "i: 42\nr: -1.5e-3\ninf: -.Inf\nq: \"42\"\nt: abc\nb: true\nn: ~\ne:\nh: 0x10\n", "t.yaml");
  EXPECT_EQ(r.integer("i"), 42);
  EXPECT_EQ(r.number("r"), -1.5e-3);
  EXPECT_EQ(r.number("inf"), -std::numeric_limits<double>::infinity());
  EXPECT_EQ(r.text("q"), "42");  // quoted: text
  EXPECT_FALSE(r.is_number("q"));
  EXPECT_EQ(r.text("t"), "abc");
  EXPECT_EQ(r.text("b"), "true");
  EXPECT_FALSE(r.has("n"));  // null is absent
  EXPECT_FALSE(r.has("e"));
  EXPECT_TRUE(r.is_text("h"));
  try {
    r.number("t");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "t.yaml: t: expected a number, got text 'abc' (line 5)");
  }
}

// Found by fuzz_documents: a sidecar naming a column no flexid log has was read, and then could
// not be written back (the writer refuses it). The reader now refuses it, naming the key.
TEST(HostileYaml, ASidecarWithAColumnTheWriterWouldRefuseIsRefusedOnReading) {
  flexid::test::TempDir dir;
  LogMetadata m;
  m.sample_period_s = 1e-3;
  m.columns = {"time_s", "torque_Nm", "joint_angle_rad"};
  write_log_metadata(dir.file("run.yaml"), m, false);
  std::string text = flexid::test::slurp(dir.file("run.yaml"));
  for (std::size_t at; (at = text.find("joint_angle_rad")) != std::string::npos;) {
    text.replace(at, 15, "joiatnng_le_rad");
  }
  std::ofstream(dir.file("bad.yaml")) << text;
  try {
    read_log_metadata(dir.file("bad.yaml"));
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml: columns: unknown column 'joiatnng_le_rad'"),
              std::string::npos)
        << e.what();
  }
}

// Also found by fuzz_documents: an extra key that is no identifier read, then failed to write.
TEST(HostileYaml, ASidecarExtraKeyTheWriterWouldRefuseIsRefusedOnReading) {
  flexid::test::TempDir dir;
  LogMetadata m;
  m.sample_period_s = 1e-3;
  m.columns = {"time_s", "torque_Nm"};
  m.extra["simulator"] = "nonlinear";
  write_log_metadata(dir.file("run.yaml"), m, false);
  std::string text = flexid::test::slurp(dir.file("run.yaml"));
  text.replace(text.find("  simulator:"), 12, "  5.0s simulator:");
  std::ofstream(dir.file("bad.yaml")) << text;
  try {
    read_log_metadata(dir.file("bad.yaml"));
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(
        std::string(e.what()).find("extra.5.0s simulator: an extra key must be an identifier"),
        std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace flexid::datasets
