#include "flexid/datasets/log_io.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include "flexid/datasets/params_io.hpp"
#include "flexid_test/error_of.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::matrices_near;
using flexid::test::slurp;
using flexid::test::TempDir;

using flexid::test::error_of;

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

LogMetadata sample_metadata(double ts = 1e-3) {
  LogMetadata m;
  m.sample_period_s = ts;
  m.columns = {"time_s", "torque_Nm", "joint_angle_rad", "gauge1_per_m", "tip_m"};
  m.preset = "ist-rig";
  m.has_params = true;
  m.params = model::preset("ist-rig");
  m.elements = 2;
  m.input = "step:amplitude=-0.05,start=0.1";
  m.seed = "7";
  m.controller.type = "joint-pd";
  m.controller.gains = {{"kp", 600.0}, {"kv", 8.0}};
  m.sensors.encoder_counts_per_rev = 8000;
  m.sensors.gauge_positions_m = {0.045, 0.18, 0.32};
  m.extra["operator"] = "test";
  return m;
}

/// A log written with the time column and header text given (bypasses LogWriter's checks).
std::string raw_log(const TempDir& dir, const std::string& body, double ts = 1e-3,
                    const std::string& name = "raw.csv") {
  LogMetadata m;
  m.sample_period_s = ts;
  m.columns = {"time_s", "torque_Nm", "joint_angle_rad"};
  m.start_time_utc = "2024-01-01T00:00:00.000Z";
  write_log_metadata(sidecar_path(dir.file(name)), m, true);
  return dir.write(name, body);
}

// --- Round trip --------------------------------------------------------------------------------

// The one deadline rule the loop, the live status and the run report share: on time up to
// the period itself, late beyond it (a 1 kHz tick at exactly 1 ms met its deadline).
TEST(DeadlineRule, ALatencyUpToThePeriodIsOnTimeAndBeyondItIsAMiss) {
  EXPECT_FALSE(is_deadline_miss(0.0, 1e-3));
  EXPECT_FALSE(is_deadline_miss(1e-3, 1e-3));
  EXPECT_TRUE(is_deadline_miss(std::nextafter(1e-3, 1.0), 1e-3));
  EXPECT_TRUE(is_deadline_miss(4e-3, 1e-3));
  static_assert(!is_deadline_miss(5e-3, 5e-3));  // usable where constants are
}

TEST(LogFile, WriterAndReaderRoundTripValuesAndMetadataExactly) {
  TempDir dir;
  const std::string path = dir.file("run.csv");
  Eigen::MatrixXd rows(50, 5);
  for (int k = 0; k < rows.rows(); ++k) {
    rows.row(k) << k * 1e-3, std::sin(0.1 * k) / 3.0, 1e-9 * k * k, -4.2e-3 * k, std::exp(-k);
  }
  {
    LogWriter w(path, sample_metadata());
    for (int k = 0; k < rows.rows(); ++k) w.append(Eigen::VectorXd(rows.row(k).transpose()));
    EXPECT_EQ(w.rows_written(), 50);
  }
  const LoadedLog log = load_log(path);
  EXPECT_TRUE(log.warnings.empty());
  EXPECT_EQ(log.data.names(), sample_metadata().columns);
  EXPECT_EQ(log.data.sample_period_s(), 1e-3);
  EXPECT_TRUE(matrices_near(log.data.data(), rows, 0.0));  // shortest round-trip decimal text
  EXPECT_EQ(log.metadata.preset, "ist-rig");
  EXPECT_EQ(log.metadata.elements, 2);
  EXPECT_EQ(log.metadata.input, "step:amplitude=-0.05,start=0.1");
  EXPECT_EQ(log.metadata.seed, "7");
  EXPECT_EQ(log.metadata.controller.type, "joint-pd");
  EXPECT_EQ(log.metadata.controller.gains.at("kp"), 600.0);
  EXPECT_EQ(log.metadata.sensors.encoder_counts_per_rev, 8000.0);
  EXPECT_EQ(log.metadata.sensors.gauge_positions_m, (std::vector<double>{0.045, 0.18, 0.32}));
  EXPECT_TRUE(log.metadata.has_params);
  EXPECT_EQ(log.metadata.params.joint_coulomb_friction_n_m,
            model::preset("ist-rig").joint_coulomb_friction_n_m);
  EXPECT_EQ(log.metadata.flexid_version, FLEXID_VERSION);
  EXPECT_FALSE(log.metadata.start_time_utc.empty());
  EXPECT_EQ(log.data.metadata.at("controller.gains.kv"), "8");
  EXPECT_EQ(log.data.metadata.at("params.beam_length_m"), "0.5");
}

TEST(LogFile, CsvIsPlainHeaderPlusNumbersForPandasAndReadtable) {
  TempDir dir;
  const std::string path = dir.file("run.csv");
  {
    LogWriter w(path, sample_metadata());
    w.append(std::vector<double>{0.0, 0.5, 0.0, 0.0, 0.0});
    w.append(std::vector<double>{0.001, -0.25, 1e-5, 2.5e-3, -1e-4});
  }
  EXPECT_EQ(slurp(path),
            "time_s,torque_Nm,joint_angle_rad,gauge1_per_m,tip_m\n"
            "0,0.5,0,0,0\n"
            "0.001,-0.25,1e-05,0.0025,-1e-04\n");
  EXPECT_TRUE(std::filesystem::exists(dir.file("run.yaml")));
  const std::string side = slurp(dir.file("run.yaml"));
  EXPECT_EQ(side.rfind("%YAML 1.1\n", 0), 0u);  // the directive PyYAML and OpenCV both accept
  EXPECT_CONTAINS(side, "format: flexid-log");
  EXPECT_CONTAINS(side, "torque_Nm: N m");
}

TEST(LogFile, ChunkedReadingEqualsWholeReadAndCoversEveryRow) {
  TempDir dir;
  const std::string path = dir.file("run.csv");
  {
    LogWriter w(path, sample_metadata());
    for (int k = 0; k < 1000; ++k) w.append(std::vector<double>{k * 1e-3, 1.0 * k, 0, 0, 0});
  }
  const Dataset whole = read_log(path);
  LogReader r = LogReader::open(path);
  Eigen::MatrixXd chunk;
  Eigen::Index total = 0;
  while (Eigen::Index n = r.read(chunk, 7)) {
    EXPECT_TRUE(matrices_near(chunk, whole.data().middleRows(total, n), 0.0));
    total += n;
  }
  EXPECT_EQ(total, 1000);
  EXPECT_TRUE(r.done());
  EXPECT_EQ(r.rows_read(), 1000);
}

TEST(LogFile, StreamingReadOfALargeLogNeedsFarLessMemoryThanTheFile) {
  TempDir dir;
  const std::string path = dir.file("big.csv");
  LogMetadata m = sample_metadata(1e-4);
  std::vector<double> row(m.columns.size());
  {
    LogWriter w(path, m);
    for (int k = 0; k < 400000; ++k) {
      row[0] = k * 1e-4;
      for (std::size_t j = 1; j < row.size(); ++j) row[j] = std::sin(1e-3 * k * j) / 7.0;
      w.append(row);
    }
  }
  const auto file_bytes = std::filesystem::file_size(path);
  ASSERT_GT(file_bytes, 30u << 20);
  rusage before{};
  getrusage(RUSAGE_SELF, &before);
  LogReader r = LogReader::open(path);
  Eigen::MatrixXd chunk;
  double checksum = 0.0;
  while (Eigen::Index n = r.read(chunk, 4096)) checksum += chunk.col(1).head(n).sum();
  rusage after{};
  getrusage(RUSAGE_SELF, &after);
  EXPECT_EQ(r.rows_read(), 400000);
  EXPECT_TRUE(std::isfinite(checksum));
  // ru_maxrss is the peak in KiB: reading must not have raised it by a tenth of the file.
  EXPECT_LT((after.ru_maxrss - before.ru_maxrss) * 1024.0, 0.1 * file_bytes);
}

TEST(LogFile, WriteLogOfADatasetReadsBackTheSameDataset) {
  TempDir dir;
  Eigen::MatrixXd data(4, 2);
  data << 0.1, 1, 0.2, 2, 0.3, 3, 0.4, 4;
  const Dataset d({"torque_Nm", "joint_angle_rad"}, data, 5e-4);
  write_log(dir.file("d.csv"), d, {});
  const Dataset back = read_log(dir.file("d.csv"));
  EXPECT_EQ(back.names(), (std::vector<std::string>{"time_s", "torque_Nm", "joint_angle_rad"}));
  EXPECT_TRUE(matrices_near(back.column("torque_Nm"), data.col(0), 0.0));
  EXPECT_TRUE(matrices_near(back.time(), Eigen::Vector4d(0, 5e-4, 1e-3, 1.5e-3), 1e-15));
}

// --- Writer safety -----------------------------------------------------------------------------

TEST(LogWriterSafety, NeverOverwritesAnExistingLogOrSidecarUnlessTold) {
  TempDir dir;
  const std::string path = dir.write("keep.csv", "precious\n");
  EXPECT_CONTAINS(error_of([&] { LogWriter w(path, sample_metadata()); }), "refusing to overwrite");
  EXPECT_EQ(slurp(path), "precious\n");
  const std::string other = dir.file("other.csv");
  dir.write("other.yaml", "precious: 1\n");
  EXPECT_CONTAINS(error_of([&] { LogWriter w(other, sample_metadata()); }), "other.yaml");
  EXPECT_FALSE(std::filesystem::exists(other));
  EXPECT_EQ(slurp(dir.file("other.yaml")), "precious: 1\n");
  LogWriterOptions force;
  force.overwrite = true;
  {
    LogWriter w(path, sample_metadata(), force);
    w.append(std::vector<double>{0, 0, 0, 0, 0});
  }
  EXPECT_EQ(read_log(path).samples(), 1);
}

TEST(LogWriterSafety, RejectsUnknownColumnsNonFiniteValuesAndTimeGoingBack) {
  TempDir dir;
  LogMetadata bad = sample_metadata();
  bad.columns = {"time_s", "torque"};
  EXPECT_CONTAINS(error_of([&] { LogWriter w(dir.file("a.csv"), bad); }),
                  "unknown column 'torque'");
  bad.columns = {"torque_Nm", "time_s"};
  EXPECT_CONTAINS(error_of([&] { LogWriter w(dir.file("b.csv"), bad); }), "first column");
  LogWriter w(dir.file("c.csv"), sample_metadata());
  w.append(std::vector<double>{0.0, 0, 0, 0, 0});
  EXPECT_CONTAINS(error_of([&] {
                    w.append(std::vector<double>{0.001, NAN, 0, 0, 0});
                  }),
                  "'torque_Nm' of row 1 is not finite");
  EXPECT_CONTAINS(error_of([&] {
                    w.append(std::vector<double>{0.0, 0, 0, 0, 0});
                  }),
                  "is not after");
  EXPECT_THROW(w.append(std::vector<double>{0.001, 0}), std::invalid_argument);
}

TEST(LogWriterSafety, AfterKillMinus9TheLogReadsBackWithAtMostTheLast100msLost) {
  TempDir dir;
  const std::string path = dir.file("killed.csv");
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // A 1 kHz writer in real time: reports each appended sample's time over the pipe.
    close(fds[0]);
    LogWriter w(path, sample_metadata());
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0;; ++k) {
      std::this_thread::sleep_until(t0 + std::chrono::microseconds(1000 * k));
      const double t = k * 1e-3;
      w.append(std::vector<double>{t, 0.1, 0.0, 0.0, 0.0});
      if (write(fds[1], &t, sizeof t) != sizeof t) _exit(1);
    }
  }
  close(fds[1]);
  double last_appended = -1.0, t = 0.0;
  while (last_appended < 0.4 && read(fds[0], &t, sizeof t) == sizeof t) last_appended = t;
  ASSERT_EQ(kill(child, SIGKILL), 0);
  int status = 0;
  waitpid(child, &status, 0);
  while (read(fds[0], &t, sizeof t) == sizeof t) last_appended = t;
  close(fds[0]);
  ASSERT_TRUE(WIFSIGNALED(status));
  std::vector<std::string> warnings;
  const Dataset d = read_log(path, {}, &warnings);
  const double last_on_disk = d.time()(d.samples() - 1);
  EXPECT_GT(last_on_disk, last_appended - 0.1) << "lost more than 100 ms";
  EXPECT_LE(last_on_disk, last_appended);
}

// --- Reader: one test per malformed input ------------------------------------------------------

TEST(LogReaderRejects, EmptyFile) {
  TempDir dir;
  const std::string path = raw_log(dir, "");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:1: empty file");
}

TEST(LogReaderRejects, HeaderWithoutDataRows) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "no complete data row");
}

TEST(LogReaderRejects, MissingColumnListedInSidecar) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm\n0,1\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:1: missing column 'joint_angle_rad'");
}

TEST(LogReaderRejects, MissingRequiredColumn) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,1,0\n");
  LogReadOptions o;
  o.required_columns = {"gauge1_per_m"};
  EXPECT_CONTAINS(error_of([&] { read_log(path, o); }), "missing column 'gauge1_per_m'");
}

TEST(LogReaderRejects, MissingTimeColumnWithoutSidecar) {
  TempDir dir;
  const std::string path = dir.write("nots.csv", "torque_Nm,joint_angle_rad\n0,1\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "nots.csv:1: missing column 'time_s'");
}

TEST(LogReaderRejects, UnknownColumnWithSuggestion) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angel_rad\n0,1,0\n");
  const std::string msg = error_of([&] { read_log(path); });
  EXPECT_CONTAINS(msg, "raw.csv:1:3: unknown column 'joint_angel_rad'");
  EXPECT_CONTAINS(msg, "did you mean 'joint_angle_rad'");
}

TEST(LogReaderRejects, KnownColumnNotListedInSidecar) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad,tip_m\n0,1,0,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }),
                  "raw.csv:1:4: unknown column 'tip_m': not listed");
}

TEST(LogReaderRejects, NonNumericCell) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,1,0\n0.001,abc,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }),
                  "raw.csv:3:2 (torque_Nm): 'abc' is not a number");
}

TEST(LogReaderRejects, EmptyCell) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:2:2 (torque_Nm): empty cell");
}

TEST(LogReaderRejects, NaNCell) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,1,0\n0.001,1,NaN\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }),
                  "raw.csv:3:3 (joint_angle_rad): 'NaN' is not a finite number");
}

TEST(LogReaderRejects, InfCell) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,-inf,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }),
                  "raw.csv:2:2 (torque_Nm): '-inf' is not a finite number");
}

TEST(LogReaderRejects, WrongNumberOfCells) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,1,0\n0.001,1\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:3: expected 3 cells");
}

TEST(LogReaderRejects, TimeGoingBackwards) {
  TempDir dir;
  const std::string path =
      raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.0005,0,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:4:1 (time_s): time goes backwards");
}

TEST(LogReaderRejects, RepeatedTimeStamp) {
  TempDir dir;
  const std::string path =
      raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.001,0,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "raw.csv:4:1 (time_s): repeated time stamp");
}

TEST(LogReaderRejects, SamplePeriodJitterBeyondTolerance) {
  TempDir dir;
  const std::string path =
      raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.00202,0,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }),
                  "raw.csv:4:1 (time_s): sample interval 0.00102 s differs from the sample period");
  LogReadOptions lax;
  lax.jitter_tolerance = 0.05;
  EXPECT_EQ(read_log(path, lax).samples(), 3);
}

TEST(LogReaderRejects, MissingSamples) {
  TempDir dir;
  const std::string path =
      raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.003,0,0\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "missing samples");
}

TEST(LogReaderTolerates, MissingSamplesOfARigLogWhenAskedAndCountsThem) {
  TempDir dir;
  const std::string path = raw_log(
      dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.003,0,0\n0.004,0,0\n0.008,0,0\n");
  LogReadOptions gaps;
  gaps.allow_missing_samples = true;
  std::vector<std::string> warnings;
  const Dataset d = read_log(path, gaps, &warnings);
  EXPECT_EQ(d.samples(), 5);
  EXPECT_EQ(d.column("time_s")(4), 0.008);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "4 samples missing");  // 1 at 0.002 s, 3 at 0.005-0.007 s
  EXPECT_CONTAINS(warnings[0], "the longest 4 periods");
  // A gap that is not a whole number of periods is still jitter, and an error.
  const std::string odd = raw_log(
      dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0,0\n0.0035,0,0\n", 1e-3, "odd.csv");
  EXPECT_CONTAINS(error_of([&] { read_log(odd, gaps); }), "sample interval 0.0025 s differs");
}

TEST(LogReaderRejects, HeaderlessFileInLogFormat) {
  TempDir dir;
  const std::string path = dir.write("plain.csv", "0,1,2\n0.001,1,2\n");
  EXPECT_CONTAINS(error_of([&] { read_log(path); }), "plain.csv:1:1: expected a header line");
}

TEST(LogReaderRejects, BadSidecar) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n");
  dir.write("raw.yaml", "format: flexid-log\nformat_version: 1\nsample_period: 0.001\n");
  const std::string msg = error_of([&] { read_log(path); });
  EXPECT_CONTAINS(msg, "raw.yaml: sample_period: unknown key 'sample_period'");
  EXPECT_CONTAINS(msg, "did you mean 'sample_period_s'");
}

TEST(LogReaderRejects, MissingSidecarWhenRequired) {
  TempDir dir;
  const std::string path = dir.write("a.csv", "time_s,torque_Nm\n0,0\n0.001,0\n");
  LogReadOptions o;
  o.allow_missing_sidecar = false;
  EXPECT_CONTAINS(error_of([&] { read_log(path, o); }), "missing sidecar");
}

// --- Reader: tolerated inputs --------------------------------------------------------------------

TEST(LogReaderTolerates, TruncatedLastLineKeepsCompleteRowsAndWarns) {
  TempDir dir;
  const std::string path =
      raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0.5,0.25\n0.002,0.5,0.2");
  std::vector<std::string> warnings;
  const Dataset d = read_log(path, {}, &warnings);
  EXPECT_EQ(d.samples(), 2);
  EXPECT_EQ(d.column("joint_angle_rad")(1), 0.25);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "raw.csv:4: last line is incomplete");
  EXPECT_CONTAINS(warnings[0], "kept 2 complete rows");
}

TEST(LogReaderTolerates, TruncatedLastLineMidCell) {
  TempDir dir;
  const std::string path = raw_log(dir, "time_s,torque_Nm,joint_angle_rad\n0,0,0\n0.001,0.");
  std::vector<std::string> warnings;
  EXPECT_EQ(read_log(path, {}, &warnings).samples(), 1);
  EXPECT_EQ(warnings.size(), 1u);
}

TEST(LogReaderTolerates, MissingSidecarTakesSamplePeriodFromDataAndWarns) {
  TempDir dir;
  const std::string path =
      dir.write("pandas.csv", "time_s,torque_Nm\r\n0,1\r\n0.0005,2\r\n0.001,3\r\n");
  std::vector<std::string> warnings;
  const Dataset d = read_log(path, {}, &warnings);
  EXPECT_EQ(d.sample_period_s(), 0.0005);
  EXPECT_EQ(d.samples(), 3);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_CONTAINS(warnings[0], "no sidecar");
}

TEST(LogReaderTolerates, ExtensionColumnsForControllerAndSimulationSignals) {
  EXPECT_TRUE(is_known_column("ctrl_error_rad"));
  EXPECT_TRUE(is_known_column("ctrl_integrator_Nm"));
  EXPECT_TRUE(is_known_column("sim_hub_rate_rad_s"));
  EXPECT_TRUE(is_known_column("gauge4_per_m"));
  EXPECT_FALSE(is_known_column("ctrl_error"));
  EXPECT_FALSE(is_known_column("gauge0_per_m"));
  EXPECT_FALSE(is_known_column("Torque_Nm"));
  EXPECT_EQ(column_unit("sim_hub_rate_rad_s"), "rad/s");
  EXPECT_EQ(column_unit("gauge2_per_m"), "1/m");
  EXPECT_EQ(column_unit("torque_cmd_Nm"), "N m");
  EXPECT_EQ(column_unit("time_s"), "s");
}

// --- Plain numeric files ----------------------------------------------------------------------

TEST(PlainNumericFile, WhitespaceSeparatedWithSkippedColumnAndGeneratedTime) {
  TempDir dir;
  const std::string path = dir.write("rig.dat", "1.0  99 0.5\n2.0\t99  0.25\n 3.0 99 0.125\n");
  PlainFormat f;
  f.columns = {"torque_Nm", "skip", "joint_angle_rad"};
  f.sample_period_s = 2e-3;
  const Dataset d = read_plain_log(path, f);
  EXPECT_EQ(d.names(), (std::vector<std::string>{"time_s", "torque_Nm", "joint_angle_rad"}));
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector3d(0, 2e-3, 4e-3), 1e-15));
  EXPECT_TRUE(matrices_near(d.column("joint_angle_rad"), Eigen::Vector3d(0.5, 0.25, 0.125), 0.0));
  EXPECT_EQ(d.sample_period_s(), 2e-3);
}

TEST(PlainNumericFile, CommaSeparatedWithTimeColumnAndForeignHeaderLine) {
  TempDir dir;
  const std::string path = dir.write("rig.csv", "t;u;y\n0.1, 5, 7\n0.2, 6, 8\n");
  PlainFormat f;
  f.columns = {"time_s", "torque_Nm", "tip_m"};
  f.sample_period_s = 0.1;
  f.skip_lines = 1;
  const Dataset d = read_plain_log(path, f);
  EXPECT_TRUE(matrices_near(d.time(), Eigen::Vector2d(0.1, 0.2), 0.0));
  EXPECT_TRUE(matrices_near(d.column("tip_m"), Eigen::Vector2d(7, 8), 0.0));
}

TEST(PlainNumericFile, TimeStampsAreCheckedAgainstTheGivenPeriod) {
  TempDir dir;
  const std::string path = dir.write("rig.txt", "0 1\n0.1 1\n0.25 1\n");
  PlainFormat f;
  f.columns = {"time_s", "torque_Nm"};
  f.sample_period_s = 0.1;
  EXPECT_CONTAINS(error_of([&] { read_plain_log(path, f); }),
                  "rig.txt:3:1 (time_s): sample interval");
}

TEST(PlainNumericFile, WrongCellCountAndBadRolesAreNamed) {
  TempDir dir;
  const std::string path = dir.write("rig.txt", "0 1\n0.1\n");
  PlainFormat f;
  f.columns = {"time_s", "torque_Nm"};
  f.sample_period_s = 0.1;
  EXPECT_CONTAINS(error_of([&] { read_plain_log(path, f); }), "rig.txt:2: expected 2 cells");
  f.columns = {"time", "torque_Nm"};
  EXPECT_CONTAINS(error_of([&] { read_plain_log(path, f); }), "'time' is not a known column");
  f.columns = {"time_s", "torque_Nm"};
  f.sample_period_s = 0.0;
  EXPECT_CONTAINS(error_of([&] { read_plain_log(path, f); }), "need the sample period");
  const std::string empty = dir.write("empty.txt", "");
  f.sample_period_s = 0.1;
  EXPECT_CONTAINS(error_of([&] { read_plain_log(empty, f); }), "empty file");
}

}  // namespace
}  // namespace flexid::datasets
