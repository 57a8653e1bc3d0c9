// No command writes over a file it read (issue 15, "outputs that never clobber"): by name, by
// symlink or by hard link, with or without --force. The input is left byte for byte.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cli_runner.hpp"

namespace flexid::test {
namespace {

TEST(CliNoClobber, AnOutputThatIsAnInputIsRefusedEvenWithForceByNameLinkOrSymlink) {
  TempDir dir;
  const std::string model = dir.file("m.yaml");
  ASSERT_EQ(run_flexid("model --preset ist --format yaml --out " + model).exit_code, 0);
  const std::string before = slurp(model);
  ASSERT_EQ(::symlink(model.c_str(), dir.file("sym.yaml").c_str()), 0);
  ASSERT_EQ(::link(model.c_str(), dir.file("hard.yaml").c_str()), 0);
  for (const std::string out : {model, dir.file("sym.yaml"), dir.file("hard.yaml")}) {
    const CommandResult r =
        run_flexid("design inversion --model " + model + " --yf 0.3 --tf 1.5 --force --out " + out);
    EXPECT_NE(r.exit_code, 0) << out << "\n" << r.output;
    EXPECT_NE(r.output.find("a file this command read as input"), std::string::npos) << r.output;
    EXPECT_EQ(slurp(model), before) << "the model was replaced through " << out;
  }
  // A different file is written as usual.
  EXPECT_EQ(run_flexid("design inversion --model " + model + " --yf 0.3 --tf 1.5 --out " +
                       dir.file("c.yaml"))
                .exit_code,
            0);
}

TEST(CliNoClobber, ALogIsNeverReplacedByAModelIdentifiedFromIt) {
  TempDir dir;
  const std::string log = dir.file("run.csv");
  ASSERT_EQ(
      run_flexid("simulate --preset ist --input prbs:amplitude=0.01,hold=0.01 --duration 2 --out " +
                 log)
          .exit_code,
      0);
  const std::string csv = slurp(log), sidecar = slurp(dir.file("run.yaml"));
  // The model would go to the log's own sidecar.
  const CommandResult r =
      run_flexid("identify arx " + log + " --force --out " + dir.file("run.yaml"));
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("a file this command read as input"), std::string::npos) << r.output;
  EXPECT_EQ(slurp(dir.file("run.yaml")), sidecar);
  EXPECT_EQ(slurp(log), csv);
}

}  // namespace
}  // namespace flexid::test
