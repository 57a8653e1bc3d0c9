#include "flexid/datasets/log_import.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

#include "flexid/datasets/params_io.hpp"
#include "flexid_test/error_of.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::matrices_near;
using flexid::test::TempDir;

using flexid::test::error_of;

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

using Names = std::vector<std::string>;

LogImportOptions with_ts(double ts) {
  LogImportOptions o;
  o.sample_period_s = ts;
  return o;
}

// --- Files from other tools ----------------------------------------------------------------------

TEST(ImportPandas, UnnamedIndexColumnIsDroppedAndTimeComesFromTheTimeColumn) {
  TempDir dir;
  // pandas.DataFrame({"time_s": ..., "torque_Nm": ...}).to_csv("df.csv")
  const std::string path =
      dir.write("df.csv", ",time_s,torque_Nm\n0,0.0,1.5\n1,0.001,2.0\n2,0.002,-0.5\n");
  std::vector<std::string> warnings;
  const Dataset d = read_any_log(path, {}, &warnings);
  EXPECT_EQ(d.names(), (Names{"time_s", "torque_Nm"}));
  EXPECT_EQ(d.sample_period_s(), 0.001);
  EXPECT_TRUE(matrices_near(d.column("torque_Nm"), Eigen::Vector3d(1.5, 2.0, -0.5), 0.0));
  EXPECT_TRUE(warnings.empty()) << warnings.front();
  EXPECT_EQ(d.metadata.at("source"), "import");
  EXPECT_EQ(d.metadata.at("extra.import_file"), path);
  EXPECT_EQ(d.metadata.at("extra.import_columns"), ",time_s,torque_Nm");
}

TEST(ImportPandas, RowIndexNeverBecomesTimeAndOwnNamesAreKept) {
  TempDir dir;
  const std::string path = dir.write("df.csv", ",u,y1\n0,1,2\n1,3,4\n2,5,6\n");
  // 0, 1, 2 is a row index, not a time base: without --ts there is no time.
  const std::string msg = error_of([&] { read_any_log(path); });
  EXPECT_CONTAINS(msg, "df.csv:1: no time column and no sample period");
  EXPECT_CONTAINS(msg, "--ts");
  const Dataset d = read_any_log(path, with_ts(0.01));
  EXPECT_EQ(d.names(), (Names{"time_s", "u", "y1"}));
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector3d(0.0, 0.01, 0.02), 1e-15));
  EXPECT_TRUE(matrices_near(d.column("y1"), Eigen::Vector3d(2, 4, 6), 0.0));
}

TEST(ImportPandas, NumericColumnNamesOfAnUnnamedFrameAreAHeader) {
  TempDir dir;
  // pandas.DataFrame(numpy_array).to_csv(): columns 0, 1 after the unnamed index.
  const std::string path = dir.write("arr.csv", ",0,1\n0,5,6\n1,7,8\n");
  LogImportOptions o = with_ts(0.5);
  o.column_map = {{"1", "tip_m"}};
  const Dataset d = read_any_log(path, o);
  EXPECT_EQ(d.names(), (Names{"time_s", "0", "tip_m"}));
  EXPECT_TRUE(matrices_near(d.column("tip_m"), Eigen::Vector2d(6, 8), 0.0));
}

TEST(ImportPandas, SlicedFrameIndexAndRRowNamesAreDroppedToo) {
  TempDir dir;
  // df.iloc[100:].to_csv(), and R's write.csv (quoted names, row names 1, 2, ...).
  const std::string sliced = dir.write("sliced.csv", ",u\n100,1\n101,2\n");
  EXPECT_EQ(read_any_log(sliced, with_ts(1.0)).names(), (Names{"time_s", "u"}));
  const std::string r = dir.write("r.csv", "\"\",\"x\",\"y\"\n\"1\",0.5,1\n\"2\",0.25,2\n");
  const Dataset d = read_any_log(r, with_ts(1.0));
  EXPECT_EQ(d.names(), (Names{"time_s", "x", "y"}));
  EXPECT_TRUE(matrices_near(d.column("x"), Eigen::Vector2d(0.5, 0.25), 0.0));
}

TEST(ImportPandas, UnnamedFirstColumnThatIsNotARowIndexIsKeptAsIndexAndCanBeTime) {
  TempDir dir;
  // df.set_index(t) with an unnamed index: the first column holds time.
  const std::string path = dir.write("t.csv", ",u\n0.5,1\n1.0,2\n1.5,3\n");
  EXPECT_EQ(read_any_log(path, with_ts(0.5)).names(), (Names{"time_s", "index", "u"}));
  LogImportOptions o;
  o.column_map = {{"index", "time_s"}};
  const Dataset d = read_any_log(path, o);
  EXPECT_EQ(d.names(), (Names{"time_s", "u"}));
  EXPECT_EQ(d.sample_period_s(), 0.5);
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector3d(0.5, 1.0, 1.5), 0.0));
}

TEST(ImportHeader, OwnColumnNamesWithMapGetFlexidRolesOthersKeepTheirNames) {
  TempDir dir;
  const std::string path =
      dir.write("rig.csv", "t,u,y1,enc\n0,0.5,1e-3,0\n0.002,0.25,2e-3,0.001\n0.004,0,3e-3,0.002\n");
  LogImportOptions o;
  o.column_map = {{"t", "time_s"}, {"u", "torque_Nm"}, {"enc", "joint_angle_rad"}};
  std::vector<std::string> warnings;
  const LoadedLog log = load_any_log(path, o);
  const Dataset& d = log.data;
  EXPECT_EQ(d.names(), (Names{"time_s", "torque_Nm", "y1", "joint_angle_rad"}));
  EXPECT_EQ(d.sample_period_s(), 0.002);
  EXPECT_TRUE(matrices_near(d.column("torque_Nm"), Eigen::Vector3d(0.5, 0.25, 0.0), 0.0));
  EXPECT_TRUE(matrices_near(d.column("y1"), Eigen::Vector3d(1e-3, 2e-3, 3e-3), 0.0));
  EXPECT_TRUE(matrices_near(d.column("joint_angle_rad"), Eigen::Vector3d(0, 0.001, 0.002), 0.0));
  EXPECT_TRUE(log.warnings.empty());
  EXPECT_EQ(log.metadata.source, "import");
  EXPECT_EQ(log.metadata.sample_period_s, 0.002);
  EXPECT_EQ(d.metadata.at("source"), "import");
  EXPECT_EQ(d.metadata.at("extra.import_map"), "enc=joint_angle_rad,t=time_s,u=torque_Nm");
  EXPECT_EQ(d.metadata.at("extra.import_columns"), "t,u,y1,enc");
}

TEST(ImportHeader, OwnNamesWithoutTimeColumnGetTimeFromTheGivenPeriod) {
  TempDir dir;
  const std::string path = dir.write("uy.csv", "u, y1\r\n1, 2\r\n3, 4\r\n");
  const Dataset d = read_any_log(path, with_ts(0.25));
  EXPECT_EQ(d.names(), (Names{"time_s", "u", "y1"}));
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector2d(0.0, 0.25), 0.0));
  EXPECT_TRUE(matrices_near(d.column("u"), Eigen::Vector2d(1, 3), 0.0));
}

TEST(ImportHeader, TimeColumnIsCheckedAgainstTheGivenPeriodAndTheMeanInterval) {
  TempDir dir;
  const std::string path = dir.write("t.csv", "time_s,u\n0,1\n0.1,1\n0.2,1\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, with_ts(0.2)); }),
                  "t.csv:3:1 (time_s): sample interval 0.1 s differs from the sample period 0.2 s");
  const std::string jitter = dir.write("j.csv", "time_s,u\n0,1\n0.1,1\n0.25,1\n0.3,1\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(jitter); }),
                  "j.csv:4:1 (time_s): sample interval 0.15");
  const std::string back = dir.write("b.csv", "time_s,u\n0,1\n0.1,1\n0.05,1\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(back); }), "b.csv:4:1 (time_s): time goes backwards");
}

TEST(ImportHeader, RoundedTimeStampsGiveTheMeanSamplePeriod) {
  TempDir dir;
  std::string text = "time_s,u\n";
  char line[64];
  for (int k = 0; k < 300; ++k) {
    std::snprintf(line, sizeof line, "%.6f,%d\n", k / 3000.0, k);
    text += line;
  }
  const Dataset d = read_any_log(dir.write("3khz.csv", text));
  // The first interval is 0.000333 (3.3e-7 s off); the mean is off by the end points' rounding
  // (5e-7 s) over 299 intervals.
  EXPECT_NEAR(d.sample_period_s(), 1.0 / 3000.0, 5e-9);
}

TEST(ImportHeader, MissingSamplesAreAcceptedWhenAskedAndCounted) {
  TempDir dir;
  const std::string path =
      dir.write("gaps.csv", "time_s,u\n0,0\n0.001,0\n0.003,0\n0.004,0\n0.008,0\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(path); }), "missing samples");
  LogImportOptions o;
  o.allow_missing_samples = true;
  std::vector<std::string> warnings;
  const Dataset d = read_any_log(path, o, &warnings);
  EXPECT_NEAR(d.sample_period_s(), 0.001, 1e-15);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "4 samples missing");
}

TEST(ImportWhitespace, MatlabSaveAsciiWithColumnsAndTs) {
  TempDir dir;
  // MATLAB: save('rig.txt', 'X', '-ascii') with X = [u y].
  const std::string path =
      dir.write("rig.txt",
                "   1.0000000e-03  -2.5000000e-02\n   2.0000000e-03  -5.0000000e-02\n"
                "   3.0000000e-03  -7.5000000e-02\n");
  LogImportOptions o = with_ts(1e-3);
  o.plain_columns = {"torque_Nm", "tip_m"};
  const Dataset d = read_any_log(path, o);
  EXPECT_EQ(d.names(), (Names{"time_s", "torque_Nm", "tip_m"}));
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector3d(0, 1e-3, 2e-3), 1e-18));
  EXPECT_TRUE(matrices_near(d.column("tip_m"), Eigen::Vector3d(-0.025, -0.05, -0.075), 0.0));
  EXPECT_EQ(d.metadata.at("source"), "import");
}

TEST(ImportWhitespace, HeaderWithSpacesAndTabs) {
  TempDir dir;
  const std::string path = dir.write("ws.dat", "time_s\ttorque_Nm  y\n0  1\t5\n0.5\t2   6\n");
  const Dataset d = read_any_log(path);
  EXPECT_EQ(d.names(), (Names{"time_s", "torque_Nm", "y"}));
  EXPECT_EQ(d.sample_period_s(), 0.5);
  EXPECT_TRUE(matrices_near(d.column("y"), Eigen::Vector2d(5, 6), 0.0));
}

TEST(ImportWhitespace, HeaderlessColumnsMaySkipAndUseOwnNames) {
  TempDir dir;
  const std::string path = dir.write("p.txt", "0 99 1\n0.1 99 2\n");
  LogImportOptions o;
  o.plain_columns = {"time_s", "skip", "y1"};
  const Dataset d = read_any_log(path, o);
  EXPECT_EQ(d.names(), (Names{"time_s", "y1"}));
  EXPECT_EQ(d.sample_period_s(), 0.1);
  o.plain_columns = {"time", "skip", "y1"};  // a near miss of time_s is a typo, not a name
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }), "did you mean 'time_s'");
}

TEST(ImportComments, CommentLinesAnywhereAndSkippedPreambleAreNotData) {
  TempDir dir;
  const std::string path = dir.write(
      "pre.csv",
      "Exported by ScopeTool 3.1\nchannels: 3\n# the header follows\nt,u\n# first block\n0,1\n"
      "\n  # indented comment\n0.1,2\n0.2,3\n# end\n");
  LogImportOptions o;
  o.skip_lines = 2;
  o.column_map = {{"t", "time_s"}};
  const Dataset d = read_any_log(path, o);
  EXPECT_EQ(d.samples(), 3);
  EXPECT_NEAR(d.sample_period_s(), 0.1, 1e-15);
  EXPECT_TRUE(matrices_near(d.column("u"), Eigen::Vector3d(1, 2, 3), 0.0));
  // Line numbers in messages count every line of the file.
  const std::string bad = dir.write("bad.csv", "junk\n# c\nt,u\n# c\n0,1\n0.1,x\n");
  o.skip_lines = 1;
  EXPECT_CONTAINS(error_of([&] { read_any_log(bad, o); }), "bad.csv:6:2 (u): 'x' is not a number");
  o.skip_lines = 9;
  EXPECT_CONTAINS(error_of([&] { read_any_log(bad, o); }), "skips the whole file (it has 6 lines)");
}

TEST(ImportTolerates, LastLineWithoutLineEndIsKeptWhenCompleteAndDroppedWhenCut) {
  TempDir dir;
  std::vector<std::string> warnings;
  const std::string whole = dir.write("w.csv", "time_s,u\n0,1\n0.1,2");
  EXPECT_EQ(read_any_log(whole, {}, &warnings).samples(), 2);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "w.csv:3: the last line has no line end: kept it");
  warnings.clear();
  const std::string cut = dir.write("c.csv", "time_s,u\n0,1\n0.1,2\n0.2,");
  EXPECT_EQ(read_any_log(cut, with_ts(0.1), &warnings).samples(), 2);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "c.csv:4: last line is incomplete");
}

// --- Bad input -----------------------------------------------------------------------------------

TEST(ImportRejects, RaggedRowWithLineAndColumn) {
  TempDir dir;
  const std::string few = dir.write("few.csv", "a,b,c\n1,2,3\n4,5\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(few, with_ts(1)); }),
                  "few.csv:3:3 (c): missing cell: the line has 2 cells, expected 3 (a, b, c)");
  const std::string many = dir.write("many.txt", "1 2\n3 4 5\n");
  LogImportOptions o = with_ts(1);
  o.plain_columns = {"u", "y"};
  EXPECT_CONTAINS(error_of([&] { read_any_log(many, o); }),
                  "many.txt:2:3: the line has 3 cells, expected 2 (u, y)");
}

TEST(ImportRejects, NonNumberCellWithLineColumnAndName) {
  TempDir dir;
  const std::string path = dir.write("nn.csv", "u,y1\n1,2\n3,oops\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, with_ts(1)); }),
                  "nn.csv:3:2 (y1): 'oops' is not a number");
  const std::string nan = dir.write("nan.csv", "u,y1\n1,NaN\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(nan, with_ts(1)); }),
                  "nan.csv:2:2 (y1): 'NaN' is not a finite number");
  const std::string empty = dir.write("empty.csv", "u,y1\n1,\n2,3\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(empty, with_ts(1)); }),
                  "empty.csv:2:2 (y1): empty cell");
}

TEST(ImportRejects, MissingTsWithoutTimeColumnNamesTheOptionAndTheLikelyTimeColumn) {
  TempDir dir;
  const std::string path = dir.write("nt.csv", "time,u\n0,1\n1,2\n");
  const std::string msg = error_of([&] { read_any_log(path); });
  EXPECT_CONTAINS(msg, "nt.csv:1: no time column and no sample period");
  EXPECT_CONTAINS(msg, "--ts SECONDS");
  EXPECT_CONTAINS(msg, "--map time=time_s");
  const std::string plain = dir.write("p.txt", "1 2\n3 4\n");
  LogImportOptions o;
  o.plain_columns = {"u", "y"};
  EXPECT_CONTAINS(error_of([&] { read_any_log(plain, o); }), "--ts");
}

TEST(ImportRejects, MapToAnUnknownRoleNamesTheClosestRole) {
  TempDir dir;
  const std::string path = dir.write("m.csv", "u,y\n1,2\n");
  LogImportOptions o = with_ts(1);
  o.column_map = {{"u", "torqe_Nm"}};
  const std::string msg = error_of([&] { read_any_log(path, o); });
  EXPECT_CONTAINS(msg, "column map 'u=torqe_Nm': 'torqe_Nm' is not a flexid column name");
  EXPECT_CONTAINS(msg, "did you mean 'torque_Nm'");
  o.column_map = {{"v", "torque_Nm"}};
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }),
                  "m.csv:1: column map 'v=torque_Nm': the file has no column 'v'");
}

TEST(ImportRejects, DuplicateRoleAfterMappingNamesBothColumns) {
  TempDir dir;
  const std::string path = dir.write("dup.csv", "u,torque_Nm\n1,2\n");
  LogImportOptions o = with_ts(1);
  o.column_map = {{"u", "torque_Nm"}};
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }),
                  "dup.csv:1:2 (torque_Nm): duplicate column 'torque_Nm': column 1 (u) is "
                  "'torque_Nm' too after the column map");
  o.column_map = {{"u", "tip_m"}, {"torque_Nm", "tip_m"}};
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }), "duplicate column 'tip_m'");
  const std::string twice = dir.write("twice.csv", "a,b,a\n1,2,3\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(twice, with_ts(1)); }),
                  "twice.csv:1:3 (a): duplicate column 'a': column 1 (a)");
}

TEST(ImportRejects, HeaderAndColumnRolesContradictions) {
  TempDir dir;
  const std::string header = dir.write("h.csv", "u,y\n1,2\n");
  LogImportOptions o = with_ts(1);
  o.plain_columns = {"torque_Nm", "tip_m"};
  EXPECT_CONTAINS(error_of([&] { read_any_log(header, o); }),
                  "h.csv:1: the file has a header line (u, y): plain_columns (--columns)");
  const std::string plain = dir.write("p.csv", "1,2\n3,4\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(plain, with_ts(1)); }), "p.csv:1: no header line");
  o.plain_columns = {"torque_Nm"};
  EXPECT_CONTAINS(error_of([&] { read_any_log(plain, o); }), "names 1 columns (torque_Nm) but");
  const std::string mixed = dir.write("mx.csv", "time,1,2\n0,1,2\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(mixed, with_ts(1)); }),
                  "mx.csv:1:1: expected a header line of column names or a line of numbers");
  const std::string semi = dir.write("s.csv", "a;b\n1;2\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(semi, with_ts(1)); }), "semicolon-separated");
  const std::string only = dir.write("o.csv", "# nothing here\n\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(only, with_ts(1)); }),
                  "only comments and blank lines");
  const std::string headonly = dir.write("ho.csv", "u,y\n# no rows\n");
  EXPECT_CONTAINS(error_of([&] { read_any_log(headonly, with_ts(1)); }), "no complete data row");
}

TEST(ImportRejects, LineLongerThanTheLimitInsteadOfGrowingMemory) {
  TempDir dir;
  const std::string path = dir.write("long.csv", "u\n" + std::string((1 << 20) + 100, '1'));
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, with_ts(1)); }),
                  "long.csv:2: line longer than 1048576 bytes");
  // The flexid log reader shares the bound.
  LogMetadata m;
  m.sample_period_s = 1e-3;
  m.columns = {"time_s", "torque_Nm"};
  const std::string log =
      dir.write("run.csv", "time_s,torque_Nm\n0,1\n" + std::string(3 << 20, '2'));
  write_log_metadata(sidecar_path(log), m, false);
  EXPECT_CONTAINS(error_of([&] { read_any_log(log); }),
                  "run.csv:3: line longer than 1048576 bytes");
}

TEST(ImportRejects, NearMissOfAFlexidNameIsKeptButWarned) {
  TempDir dir;
  const std::string path = dir.write("typo.csv", "time_s,joint_angel_rad\n0,1\n1,2\n");
  std::vector<std::string> warnings;
  const Dataset d = read_any_log(path, {}, &warnings);
  EXPECT_TRUE(d.has("joint_angel_rad"));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "typo.csv:1:2 (joint_angel_rad)");
  EXPECT_CONTAINS(warnings[0], "did you mean 'joint_angle_rad'");
}

TEST(ImportRejects, RequiredColumnMissingAfterMapping) {
  TempDir dir;
  const std::string path = dir.write("r.csv", "time_s,u\n0,1\n1,2\n");
  LogImportOptions o;
  o.required_columns = {"torque_Nm"};
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }),
                  "r.csv:1: missing column 'torque_Nm' (columns: time_s, u; give a column that "
                  "role with column_map, --map NAME=torque_Nm)");
  o.column_map = {{"u", "torque_Nm"}};
  EXPECT_TRUE(read_any_log(path, o).has("torque_Nm"));
}

// --- flexid logs through the same entry point
// ------------------------------------------------------

TEST(ImportFlexidLog, LogWithSidecarReadsIdenticallyToReadLog) {
  TempDir dir;
  const std::string path = dir.file("run.csv");
  LogMetadata m;
  m.sample_period_s = 1e-3;
  m.columns = {"time_s", "torque_Nm", "joint_angle_rad", "gauge1_per_m"};
  m.has_params = true;
  m.params = model::preset("ist-rig");
  m.controller.type = "joint-pd";
  m.controller.gains = {{"kp", 600.0}, {"kv", 8.0}};
  m.sensors.gauge_positions_m = {0.045};
  {
    LogWriter w(path, m);
    for (int k = 0; k < 40; ++k) {
      w.append(std::vector<double>{k * 1e-3, std::sin(0.3 * k), 1e-4 * k, -2e-3 * std::cos(k)});
    }
  }
  std::vector<std::string> w1, w2;
  const Dataset a = read_log(path, {}, &w1);
  const Dataset b = read_any_log(path, {}, &w2);
  EXPECT_EQ(a.names(), b.names());
  EXPECT_EQ(a.sample_period_s(), b.sample_period_s());
  EXPECT_TRUE(matrices_near(a.data(), b.data(), 0.0));
  EXPECT_EQ(a.metadata, b.metadata);
  EXPECT_EQ(w1, w2);
  EXPECT_EQ(b.metadata.at("source"), "simulation");
  const LoadedLog full = load_any_log(path);
  EXPECT_EQ(full.metadata.sensors.gauge_positions_m, (std::vector<double>{0.045}));
  // Its period is checked like read_log checks it, and it takes no import options.
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, with_ts(2e-3)); }),
                  "sample_period_s is 0.001 s");
  LogImportOptions o;
  o.column_map = {{"torque_Nm", "torque_cmd_Nm"}};
  EXPECT_CONTAINS(error_of([&] { read_any_log(path, o); }), "run.csv: a flexid log (its sidecar");
  // The strict reader still rejects what it always rejected, e.g. a comment line.
  const std::string text = flexid::test::slurp(path);
  const std::string commented = dir.write("c.csv", text + "# note\n");
  write_log_metadata(sidecar_path(commented), read_log_metadata(dir.file("run.yaml")), false);
  EXPECT_CONTAINS(error_of([&] { read_any_log(commented); }), "c.csv:42:1 (time_s): '# note'");
}

TEST(ImportFlexidLog, LogWithoutSidecarReadsTheSameNumbersAndWarns) {
  TempDir dir;
  const std::string path =
      dir.write("ns.csv", "time_s,torque_Nm\r\n0,1\r\n0.0005,2\r\n0.001,3\r\n");
  std::vector<std::string> w1, w2;
  const Dataset a = read_log(path, {}, &w1);
  const Dataset b = read_any_log(path, {}, &w2);
  EXPECT_EQ(a.names(), b.names());
  EXPECT_EQ(a.sample_period_s(), b.sample_period_s());
  EXPECT_TRUE(matrices_near(a.data(), b.data(), 0.0));
  ASSERT_EQ(w2.size(), 1u);
  EXPECT_CONTAINS(w2[0], "no sidecar");
}

}  // namespace
}  // namespace flexid::datasets
