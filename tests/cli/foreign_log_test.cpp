// Every command that takes a log reads the files users have from other tools: a pandas
// DataFrame.to_csv file (index column, the lab's own column names, mapped with --map), a MATLAB
// `save -ascii` file (whitespace, no header: --columns and --ts), with # comments and a
// preamble (--skip-lines). The numbers must be the ones of the flexid log they were made from.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iomanip>

#include "cli_runner.hpp"
#include "flexid/datasets/log_io.hpp"
#include "flexid/datasets/model_file.hpp"

namespace flexid {
namespace {

using test::CommandResult;
using test::run_flexid;

const std::string kData = std::string(FLEXID_SOURCE_DIR) + "/datasets/";
const char* kRoles[] = {"time_s",       "torque_Nm",    "joint_angle_rad",
                        "gauge1_per_m", "gauge2_per_m", "gauge3_per_m",
                        "tip_m"};
const char* kOwn[] = {"t", "u", "enc", "sg1", "sg2", "sg3", "y"};
const std::string kMap =
    "--map t=time_s,u=torque_Nm,enc=joint_angle_rad,sg1=gauge1_per_m,sg2=gauge2_per_m "
    "--map sg3=gauge3_per_m,y=tip_m";

// The shipped step log as pandas writes it (index column first, own names), behind a preamble
// and with comment lines, and as MATLAB's save -ascii writes it (no header, spaces).
void write_foreign_copies(const std::string& pandas, const std::string& ascii) {
  const datasets::Dataset d = datasets::read_log(kData + "ist-step-identification.csv");
  std::ofstream p(pandas), a(ascii);
  p << std::setprecision(17) << "exported by the lab's DAQ\nrun 42\n# columns below\n,";
  for (int j = 0; j < 7; ++j) p << kOwn[j] << (j < 6 ? "," : "\n");
  a << std::setprecision(17) << std::scientific;
  for (int i = 0; i < d.samples(); ++i) {
    if (i == 100) p << "# operator note: arm touched at 0.05 s\n";
    p << i;
    for (int j = 0; j < 7; ++j) p << "," << d.column(kRoles[j])(i);
    p << "\n";
    for (int j = 1; j < 7; ++j) a << "  " << d.column(kRoles[j])(i);
    a << "\n";
  }
}

std::string detail(const CommandResult& r, const std::string& key) {
  const auto at = r.output.find(key);
  return at == std::string::npos ? "" : r.output.substr(at, r.output.find('\n', at) - at);
}

TEST(ForeignLogs, EveryCommandThatTakesALogReadsPandasAndMatlabFilesWithTheSameNumbers) {
  test::TempDir dir;
  const std::string pandas = dir.file("daq.csv"), ascii = dir.file("daq.txt");
  write_foreign_copies(pandas, ascii);
  const std::string shipped = kData + "ist-step-identification.csv";
  // identify: own names as --input/--output, or roles through --map; same model either way,
  // and the same as from the flexid log.
  CommandResult ref = run_flexid("identify arx " + shipped + " --orders 4,4,1");
  ASSERT_EQ(ref.exit_code, 0) << ref.output;
  CommandResult own =
      run_flexid("identify arx " + pandas +
                 " --skip-lines 2 --map t=time_s --input u --output y --orders 4,4,1 "
                 "--out " +
                 dir.file("own.yaml"));
  ASSERT_EQ(own.exit_code, 0) << own.output;
  CommandResult mapped = run_flexid("identify arx " + pandas + " --skip-lines 2 " + kMap +
                                    " --orders 4,4,1 --out " + dir.file("arx.yaml"));
  ASSERT_EQ(mapped.exit_code, 0) << mapped.output;
  CommandResult matlab = run_flexid(
      "identify arx " + ascii +
      " --columns torque_Nm,joint_angle_rad,gauge1_per_m,gauge2_per_m,gauge3_per_m,tip_m "
      "--ts 0.0005 --orders 4,4,1");
  ASSERT_EQ(matlab.exit_code, 0) << matlab.output;
  for (const auto* r : {&own, &mapped, &matlab}) {
    EXPECT_EQ(detail(*r, "fit"), detail(ref, "fit")) << r->output;
  }
  const datasets::ModelFile m = datasets::load_model_file(dir.file("own.yaml"));
  EXPECT_EQ(m.inputs, (std::vector<std::string>{"u"}));  // the model keeps the log's own names
  // validate, with the model's own names or mapped ones.
  CommandResult r = run_flexid("validate " + dir.file("own.yaml") + " " + pandas +
                               " --skip-lines 2 --map t=time_s");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_flexid("validate " + dir.file("arx.yaml") + " " + pandas + " --skip-lines 2 " + kMap);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // greybox (needs the roles; no sidecar, so the beam from --preset) and refine.
  r = run_flexid("greybox " + pandas + " --skip-lines 2 " + kMap + " --preset ist-rig --method sg");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_flexid("refine " + pandas + " --skip-lines 2 " + kMap +
                 " --preset ist-rig --free EI --quiet --max-iterations 5");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // report model and report run.
  r = run_flexid("report model " + dir.file("arx.yaml") + " --log " + pandas + " --skip-lines 2 " +
                 kMap + " --out " + dir.file("m.html"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_flexid("report run " + pandas + " --skip-lines 2 " + kMap + " --out " +
                 dir.file("r.html"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // rig replay feeds the mapped sensor columns to a controller.
  const std::string ctrl = dir.file("c.yaml");
  ASSERT_EQ(
      run_flexid("design inversion --preset ist-rig --yf -0.1 --tf 1 --ts 0.0005 --out " + ctrl)
          .exit_code,
      0);
  r = run_flexid("rig run --backend replay:" + pandas + " --skip-lines 2 " + kMap +
                 " --controller " + ctrl + " --duration 0.5 --no-realtime --out " +
                 dir.file("replay.csv"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST(ForeignLogs, BadImportOptionsAndCellsAreLocatedErrors) {
  test::TempDir dir;
  const std::string pandas = dir.file("daq.csv"), ascii = dir.file("daq.txt");
  write_foreign_copies(pandas, ascii);
  CommandResult r = run_flexid("identify arx " + pandas + " --skip-lines 2 --map u=torqe_Nm");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("torque_Nm"), std::string::npos) << r.output;  // the closest role
  r = run_flexid("identify arx " + ascii +
                 " --columns torque_Nm,joint_angle_rad,gauge1_per_m,"
                 "gauge2_per_m,gauge3_per_m,tip_m");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--ts"), std::string::npos) << r.output;
  std::ofstream(dir.file("bad.csv")) << "t,u,y\n0,1,2\n0.001,x,3\n";
  r = run_flexid("identify arx " + dir.file("bad.csv") + " --map t=time_s --input u --output y");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("bad.csv:3:2"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace flexid
