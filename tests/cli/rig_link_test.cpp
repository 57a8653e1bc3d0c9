// The rig link's command-line surface (issue 14): keys, the explicit --insecure opt-out and
// the options that were silently wrong before, each refused with the fix named.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <string>

#include "cli_runner.hpp"

namespace flexid::test {
namespace {

TEST(CliRigLink, KeygenWritesAPrivateKeyAndNeverReplacesOne) {
  TempDir dir;
  const std::string key = dir.file("rig.key");
  const CommandResult r = run_flexid("rig keygen --out " + key);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("key id "), std::string::npos) << r.output;
  struct stat st {};
  ASSERT_EQ(::stat(key.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  const std::string before = slurp(key);
  const CommandResult again = run_flexid("rig keygen --out " + key);
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.output.find(key), std::string::npos) << again.output;
  EXPECT_EQ(slurp(key), before);
}

TEST(CliRigLink, AUdpRunNeedsAKeyOrAnExplicitInsecure) {
  TempDir dir;
  const CommandResult r = run_flexid(
      "rig excite --backend udp://127.0.0.1:5999 --input zero --out " + dir.file("run.csv"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--key FILE"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--insecure"), std::string::npos) << r.output;
  const CommandResult e = run_flexid("rig-emulator --listen 127.0.0.1:0 --duration 0.1");
  EXPECT_EQ(e.exit_code, 2) << e.output;
  EXPECT_NE(e.output.find("--key FILE"), std::string::npos) << e.output;
}

TEST(CliRigLink, AKeyOthersCanReadIsRefusedWithTheChmodToRunAndNothingStarts) {
  TempDir dir;
  const std::string key = make_rig_key(dir.file("rig.key"));
  ::chmod(key.c_str(), 0644);
  const CommandResult r =
      run_flexid("rig-emulator --listen 127.0.0.1:0 --duration 0.1 --key " + key);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("chmod 600 " + key), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("serving"), std::string::npos) << r.output;
}

TEST(CliRigLink, InsecureServesVersionOneWithAWarning) {
  const CommandResult r =
      run_flexid("rig-emulator --listen 127.0.0.1:0 --duration 0.05 --insecure");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("warning: --insecure"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("protocol v1 (insecure)"), std::string::npos) << r.output;
}

TEST(CliRigLink, PortsWatchdogsProbabilitiesAndPublicAddressesAreChecked) {
  TempDir dir;
  const std::string key = make_rig_key(dir.file("rig.key"));
  const std::string emu = "rig-emulator --duration 0.05 --key " + key + " ";
  struct Case {
    std::string args, expected;
  };
  const Case cases[] = {
      {"--listen 127.0.0.1:99999", "0..65535"},   // was 34463
      {"--listen 127.0.0.1:-5", "0..65535"},      // was 65531
      {"--listen 0.0.0.0:0", "--listen-public"},  // served the network silently
      {"--listen 127.0.0.1:0 --watchdog-ms 0", "--watchdog-ms"},
      {"--listen 127.0.0.1:0 --watchdog-ms -5", "--watchdog-ms"},
      {"--listen 127.0.0.1:0 --loss 1.5", "--loss"},
      {"--listen 127.0.0.1:0 --duplicate nan", "--duplicate"},
      {"--listen 127.0.0.1:0 --jitter-ms inf", "--jitter-ms"},
  };
  for (const Case& c : cases) {
    const CommandResult r = run_flexid(emu + c.args);
    EXPECT_NE(r.exit_code, 0) << c.args << ": " << r.output;
    EXPECT_NE(r.output.find(c.expected), std::string::npos) << c.args << ": " << r.output;
    EXPECT_EQ(r.output.find("serving"), std::string::npos) << c.args << ": " << r.output;
  }
  const CommandResult ok = run_flexid(emu + "--listen 0.0.0.0:0 --listen-public");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_NE(ok.output.find("warning: --listen-public"), std::string::npos) << ok.output;
  const CommandResult nowd = run_flexid(emu + "--listen 127.0.0.1:0 --no-watchdog");
  EXPECT_EQ(nowd.exit_code, 0) << nowd.output;
  EXPECT_NE(nowd.output.find("warning: --no-watchdog"), std::string::npos) << nowd.output;
  const CommandResult bind =
      run_flexid("rig excite --backend udp://127.0.0.1:5999 --key " + key +
                 " --bind 127.0.0.1:70000 --input zero --out " + dir.file("x.csv"));
  EXPECT_NE(bind.exit_code, 0);
  EXPECT_NE(bind.output.find("0..65535"), std::string::npos) << bind.output;
}

TEST(CliRigLink, RigCheckReportsWakeUpLatencyPercentilesAndAVerdict) {
  const CommandResult r = run_flexid("rig check --duration 0.3 --no-realtime");
  EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 4) << r.output;
  for (const char* key : {"wakeup_p50_us: ", "wakeup_p999_us: ", "holds_period: ",
                          "holds_sensor_timeout: ", "suggested_sensor_timeout_periods: "}) {
    EXPECT_NE(r.output.find(key), std::string::npos) << key << "\n" << r.output;
  }
  EXPECT_NE(r.output.find("samples: 300"), std::string::npos) << r.output;
  // Exit 4 exactly when the verdict says a check fails, with the advice.
  const bool fails = r.output.find("holds_period: no") != std::string::npos ||
                     r.output.find("holds_sensor_timeout: no") != std::string::npos;
  EXPECT_EQ(r.exit_code == 4, fails) << r.output;
}

}  // namespace
}  // namespace flexid::test
