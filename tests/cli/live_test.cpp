// flexid rig excite --serve / --mcap end to end (issue 20): the simulated rig runs while
// headless Chromium opens the live page and npm @foxglove/ws-protocol's client connects
// (tests/live/live_check.cjs), a second client stalls, and the MCAP recording is read back by
// npm @mcap/core (tests/live/mcap_check.cjs). The loop's deadline misses are counted against
// the same run without --serve.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"

namespace {

using flexid::test::run_flexid;
using flexid::test::run_shell;
using flexid::test::slurp;
using flexid::test::TempDir;
namespace ds = flexid::datasets;

const std::string kSource = FLEXID_SOURCE_DIR;
const std::string kModules = kSource + "/report/web/node_modules";

// playwright-core needs Node.js 20 or later (its package's engines field).
bool have_node_tools() {
  return run_shell(
             "command -v chromium && node -e "
             "'process.exit(parseInt(process.versions.node) >= 20 ? 0 : 1)'")
                 .exit_code == 0 &&
         std::ifstream(kModules + "/@foxglove/ws-protocol/package.json").good() &&
         std::ifstream(kModules + "/@mcap/core/package.json").good() &&
         std::ifstream(kModules + "/fzstd/package.json").good();
}

nlohmann::json node_json(const std::string& script_and_args) {
  const auto r =
      run_shell("FLEXID_WEB_MODULES='" + kModules + "' timeout 120 node " + script_and_args);
  const std::size_t brace = r.output.rfind("\n{", r.output.size() - 2);
  try {
    return nlohmann::json::parse(r.output.substr(brace == std::string::npos ? 0 : brace + 1));
  } catch (const std::exception&) {
    ADD_FAILURE() << script_and_args << " failed: " << r.output;
    return nlohmann::json::object();
  }
}

long long deadline_misses(const std::string& log) {
  const ds::LogMetadata meta = ds::read_log_metadata(ds::sidecar_path(log));
  return std::stoll(meta.extra.at("rig_timing_deadline_misses"));
}

// Paced at 1 kHz (--backend sim), with the live RLS so that every topic has messages.
const std::string kExcite = "rig excite --input prbs:amplitude=0.02,bits=10,hold=0.005 --live-rls ";

// Starts `flexid ARGS --serve ADDRESS` (by default 127.0.0.1:0, any free port) on a thread
// and returns the URL it prints (empty when none came within 4 s); `printed` collects its
// output.
struct ServedRun {
  std::thread thread;
  std::string url;
  ServedRun(const std::string& args, const std::string& printed,
            const std::string& address = "127.0.0.1:0") {
    thread = std::thread([args, printed, address] {
      run_shell(std::string(FLEXID_BINARY) + " " + args + " --serve " + address + " > '" + printed +
                "' 2>&1");
    });
    for (int i = 0; i < 400 && url.empty(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      const std::string text = slurp(printed);
      const std::size_t at = text.find("live view: http://");
      const std::size_t end = at == std::string::npos ? at : text.find(' ', at + 11);
      if (end != std::string::npos) url = text.substr(at + 11, end - at - 11);
    }
  }
  ~ServedRun() {
    if (thread.joinable()) thread.join();
  }
};

// Issue 20: while the paced simulated rig runs at 1 kHz, Foxglove's own client library and the
// page in headless Chromium both see it; the MCAP recording holds every logged sample.
TEST(RigLiveView, FoxgloveClientAndThePageSeeTheRunAndMcapHoldsEverySample) {
  if (!have_node_tools()) GTEST_SKIP() << "node, chromium or report/web's npm packages missing";
  TempDir dir;
  const std::string printed = dir.file("served.txt");
  nlohmann::json b;
  {
    // 10 s: the clients' 4 s window lies inside the run even when node and Chromium start
    // slowly.
    ServedRun run(kExcite + "--backend sim --duration 10 --mcap " + dir.file("run.mcap") +
                      " --out " + dir.file("served.csv"),
                  printed);
    ASSERT_FALSE(run.url.empty()) << slurp(printed);
    b = node_json("'" + kSource + "/tests/live/live_check.cjs' " + run.url + " --window 4");
  }
  const std::string text = slurp(printed);
  ASSERT_TRUE(b.contains("foxglove")) << b.dump() << text;

  // Foxglove protocol, through Foxglove's own client library.
  const auto& fox = b["foxglove"];
  EXPECT_TRUE(fox["errors"].empty()) << fox["errors"].dump();
  EXPECT_EQ(fox["serverInfo"]["name"], "flexid");
  std::vector<std::string> topics;
  for (const auto& t : fox["topics"]) {
    topics.push_back(t["topic"]);
    EXPECT_EQ(t["encoding"], "json");
    EXPECT_EQ(t["schemaEncoding"], "jsonschema");
  }
  EXPECT_EQ(topics, (std::vector<std::string>{"/rig/signals", "/rig/status", "/rig/rls"}));
  // 4 s of a 200 Hz topic and a 5 Hz one; the bounds allow for 3 s of the window lost to a slow
  // start (in CI, beside another browser test, a 2 s window held 5 status messages).
  EXPECT_GT(fox["counts"].value("/rig/signals", 0), 200) << fox["counts"].dump();
  EXPECT_GT(fox["counts"].value("/rig/status", 0), 5);
  EXPECT_GE(fox["counts"].value("/rig/rls", 0), 1);
  EXPECT_TRUE(fox["first"]["/rig/signals"]["message"].contains("torque_Nm"));

  // The page: a time value within 1 s of loading, changing in the next second.
  const auto& page = b["page"];
  EXPECT_TRUE(page["console"].empty()) << page["console"].dump();
  ASSERT_FALSE(page["page_first_value_ms"].is_null()) << page.dump();
  EXPECT_LT(page["page_first_value_ms"].get<double>(), 1000.0) << page.dump();
  EXPECT_GE(page["values"].size(), 3u) << page.dump();
  EXPECT_GE(page["plots"].get<int>(), 3);
  EXPECT_NE(text.find("live view: 2 client(s)"), std::string::npos) << text;

  // The MCAP recording: every logged sample, read by @mcap/core both ways.
  const nlohmann::json m =
      node_json("'" + kSource + "/tests/live/mcap_check.cjs' " + dir.file("run.mcap"));
  ASSERT_TRUE(m.contains("counts")) << m.dump();
  EXPECT_TRUE(m["stream_done"].get<bool>());
  const ds::Dataset log = ds::read_log(dir.file("served.csv"));
  const long signals = m["counts"]["/rig/signals"].get<long>();
  EXPECT_EQ(signals, log.samples());
  EXPECT_EQ(m["indexed"]["messageCount"].get<std::string>(),
            std::to_string(signals + m["counts"]["/rig/status"].get<long>() +
                           m["counts"].value("/rig/rls", 0L)));
  EXPECT_DOUBLE_EQ(m["first"]["/rig/signals"]["message"]["time_s"].get<double>(),
                   log.column("time_s")(0));
  EXPECT_DOUBLE_EQ(m["last"]["/rig/signals"]["message"]["torque_Nm"].get<double>(),
                   log.column("torque_Nm")(log.samples() - 1));
  EXPECT_EQ(m["last"]["/rig/status"]["message"]["state"], "stopped");
  EXPECT_EQ(m["metadata"][0]["name"], "flexid.run");
  // Through the summary's indexes, as Foxglove Studio seeks: zstd chunks, every message of
  // every topic, in time order, and the metadata found by its index.
  EXPECT_GE(m["indexed"]["chunks"].get<int>(), 1);
  EXPECT_EQ(m["indexed"]["compression"], nlohmann::json::array({"zstd"}));
  EXPECT_EQ(m["indexed"]["counts"], m["counts"]);
  EXPECT_TRUE(m["indexed"]["time_ordered"].get<bool>());
  EXPECT_EQ(m["indexed"]["metadata"], nlohmann::json::array({"flexid.run"}));
}

// A page left open between runs behaves as a scope does when the model restarts: when its run
// ends it keeps trying the address, and when the next run serves there (another sessionId) it
// starts over and shows that run.
TEST(RigLiveView, ThePageReconnectsToTheNextRunOnTheSameAddressAndStartsOver) {
  if (!have_node_tools()) GTEST_SKIP() << "node, chromium or report/web's npm packages missing";
  TempDir dir;
  nlohmann::json b;
  std::thread watcher;
  std::string address;
  {
    // 6 s: Chromium has to start and load the page while this run is still served (under the
    // suite's load its start alone can take seconds).
    ServedRun first(kExcite + "--backend sim --duration 6 --out " + dir.file("one.csv"),
                    dir.file("one.txt"));
    ASSERT_FALSE(first.url.empty()) << slurp(dir.file("one.txt"));
    const std::size_t host = first.url.find("//") + 2;
    address = first.url.substr(host, first.url.find('/', host) - host);
    watcher = std::thread([&b, url = first.url] {
      b = node_json("'" + kSource + "/tests/live/live_check.cjs' " + url + " --reconnect 25");
    });
  }                                                      // the first run ends here
  std::this_thread::sleep_for(std::chrono::seconds(1));  // the page finds nobody, and retries
  {
    ServedRun second(kExcite + "--backend sim --duration 4 --out " + dir.file("two.csv"),
                     dir.file("two.txt"), address);
    EXPECT_FALSE(second.url.empty()) << slurp(dir.file("two.txt"));
    watcher.join();
  }
  ASSERT_TRUE(b.contains("reconnect")) << b.dump();
  const auto& r = b["reconnect"];
  EXPECT_TRUE(r["console"].empty()) << r.dump();
  EXPECT_EQ(r["sessions"].get<int>(), 2) << r.dump();
  EXPECT_GE(r["reconnects"].get<int>(), 1) << r.dump();
  EXPECT_GE(r["refused"].get<int>(), 1) << r.dump();  // it did try while nobody listened
  EXPECT_GE(r["plots"].get<int>(), 3) << r.dump();
  EXPECT_EQ(r["connection"], "connected");
  // The first run was seen near its end; the second from its start, counting up again.
  ASSERT_FALSE(r["first_run_last_t"].is_null()) << r.dump();
  ASSERT_GE(r["second_run_t"].size(), 3u) << r.dump();
  EXPECT_LT(r["second_run_t"][0].get<double>(), r["first_run_last_t"].get<double>()) << r.dump();
  EXPECT_LT(r["second_run_t"][0].get<double>(), r["second_run_t"][2].get<double>()) << r.dump();
}

// Issue 20: a client that subscribes and then stops reading costs the loop not one deadline
// miss. At 1 kHz this VM misses 3 to 57 deadlines in 4 s with or without a server (wake-up
// jitter of the guest), so the two counts would compare noise; at a 5 ms period a quiet machine
// misses none. A loaded one (the suite runs two tests at a time) still misses a few at random:
// up to three pairs of runs are made, and a server that cost the loop deadlines would lose
// every pair, where the guest's random misses do not. (Each served run used to lose its first
// sample: the sim's schedule ran on through the server's start-up until SimBackend re-based it
// at arm; in CI all three pairs lost by that one sample, 1:0, 1:0, 2:0.)
TEST(RigLiveView, AStalledClientCostsTheLoopNoDeadlineMiss) {
  if (!have_node_tools()) GTEST_SKIP() << "node, chromium or report/web's npm packages missing";
#if defined(__SANITIZE_ADDRESS__)
  // The flexid under test is the sanitized one: its timing (2-3 times slower in every thread)
  // is not the product's, and deadline counts say nothing about the Release loop.
  GTEST_SKIP() << "deadline counts of an AddressSanitizer build are not the loop's timing";
#endif
  const std::string args = kExcite + "--backend sim --period 0.005 --duration 4 ";
  std::string record;
  bool held = false;
  for (int pair = 0; pair < 3 && !held; ++pair) {
    TempDir dir;
    const auto base = run_flexid(args + "--out " + dir.file("base.csv"));
    ASSERT_EQ(base.exit_code, 0) << base.output;
    const std::string printed = dir.file("served.txt");
    nlohmann::json s;
    {
      ServedRun run(args + "--out " + dir.file("served.csv"), printed);
      ASSERT_FALSE(run.url.empty()) << slurp(printed);
      s = node_json("'" + kSource + "/tests/live/live_check.cjs' " + run.url +
                    " --stall-only --hold 6");
    }
    ASSERT_TRUE(s.contains("stalled")) << s.dump() << slurp(printed);
    EXPECT_EQ(s["stalled"]["subscribed"], 3);
    EXPECT_NE(slurp(printed).find("live view: 1 client(s)"), std::string::npos) << slurp(printed);
    const long long with = deadline_misses(dir.file("served.csv"));
    const long long without = deadline_misses(dir.file("base.csv"));
    record += " pair " + std::to_string(pair + 1) + ": " + std::to_string(with) + " with, " +
              std::to_string(without) + " without;";
    held = with <= without;
  }
  EXPECT_TRUE(held) << "deadline misses with a stalled client vs without:" << record;
}

TEST(RigLiveView, RefusesAPublicAddressWithoutConsentAndABadSpec) {
  TempDir dir;
  auto r = run_flexid(kExcite + "--backend sim:fast --duration 1 --serve 0.0.0.0:0 --out " +
                      dir.file("a.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--serve-public"), std::string::npos) << r.output;
  EXPECT_FALSE(std::ifstream(dir.file("a.csv")).good());  // nothing ran
  r = run_flexid(kExcite + "--backend sim:fast --duration 1 --serve 127.0.0.1 --out " +
                 dir.file("b.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("expected HOST:PORT"), std::string::npos) << r.output;
  r = run_flexid(kExcite + "--backend sim:fast --duration 1 --mcap " + dir.file("c.csv") +
                 " --out " + dir.file("c.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  // An existing MCAP file is not replaced without --force.
  std::ofstream(dir.file("keep.mcap")) << "recorded";
  r = run_flexid(kExcite + "--backend sim:fast --duration 0.5 --mcap " + dir.file("keep.mcap") +
                 " --out " + dir.file("d.csv"));
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(dir.file("keep.mcap")), "recorded");
  r = run_flexid(kExcite + "--backend sim:fast --duration 0.5 --mcap " + dir.file("e.mcap") +
                 " --mcap-compression lz4 --out " + dir.file("e.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--mcap-compression"), std::string::npos) << r.output;
  EXPECT_FALSE(std::ifstream(dir.file("e.csv")).good());  // nothing ran
}

}  // namespace
