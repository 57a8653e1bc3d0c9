#pragma once
// What every command prints, and where (docs/cli.md "Output"):
//  - results(): the human-readable summary on stdout; silent with --quiet or --format json;
//  - progress(): progress and notes on stderr; silent with --quiet;
//  - detail(): what --verbose adds on stderr (options in effect, timings, iterations);
//  - warn(): warnings on stderr, always, and listed in the JSON summary;
//  - summary(): the command's machine-readable result, printed by main as one JSON document on
//    stdout with --format json (the envelope is documented in docs/cli.md).
// main() sets the level and format from --quiet/--verbose/--format, which every leaf command
// has (main adds them), before the command's callback runs.
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

namespace flexid::cli {

enum class Verbosity { kQuiet, kNormal, kVerbose };
enum class OutputFormat { kText, kJson };

struct OutputSettings {
  Verbosity verbosity = Verbosity::kNormal;
  OutputFormat format = OutputFormat::kText;
  /// An MPI rank other than 0: no JSON document either (rank 0 answers for the campaign).
  bool silent = false;
};
OutputSettings& output_settings();

std::ostream& results();
/// printf into results().
void print_result(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::ostream& progress();
std::ostream& detail();
/// Prints "flexid <command>: warning: <text>" on stderr and records it for the JSON summary.
void warn(const std::string& command, const std::string& text);

/// Records a warning for the JSON summary that the text output already shows.
void record_warning(const std::string& text);

bool quiet();
bool verbose();
bool json_output();

/// The command's result object ("result" in the JSON envelope); commands fill it as they go.
nlohmann::json& summary();
/// Files the command wrote, in order ("wrote" in the JSON envelope).
void record_written(const std::string& path);

/// The whole JSON document: command, exit code, wrote, warnings, result (and error).
nlohmann::json json_envelope(const std::string& command, int exit_code, const std::string& error);

/// A vector as a JSON array; NaN and infinities as null (JSON has no numbers for them).
nlohmann::json to_json(const Eigen::Ref<const Eigen::VectorXd>& v);
/// A number, NaN and infinities as null.
nlohmann::json to_json(double x);

}  // namespace flexid::cli
