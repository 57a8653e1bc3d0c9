#pragma once
// A campaign's directory (docs/scenarios.md, "Campaign directories"):
//   OUT/campaign.yaml  which scenario file (by SHA-256), how many runs, which shard, and after
//                      each merge how many runs are finished and which are missing;
//   OUT/rows/*.csv     journals: every process (every MPI rank) appends each finished run's row
//                      as it finishes, one write per row, so a process killed at any moment
//                      (SIGKILL) keeps every finished run;
//   OUT/summary.csv    the rows of every run, in run order: the journals merged when the
//                      invocation ends (the journals are then removed).
// Rows carry their run number (the first column), so shards (`--shard K/N`), journals of
// killed processes and earlier summaries merge (`scenarios merge`, `--resume`) into the summary
// a single run gives, byte for byte. The merge streams: its memory does not grow with the
// number of rows.
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace flexid::studies {

struct CampaignState {
  std::string scenario_file;    ///< As given on the command line.
  std::string scenario_sha256;  ///< Of the file's bytes: which campaign the rows belong to.
  std::size_t runs_total = 0;   ///< Of the whole campaign (scenario_run_count).
  std::string shard;            ///< "K/N", or empty for the whole campaign.
  // As of the last merge (zero and empty before the first):
  std::size_t runs_finished = 0;  ///< Rows of summary.csv.
  std::size_t runs_failed = 0;    ///< Rows whose pass column is "fail".
  /// The runs of the campaign (of the shard, for a shard) that summary.csv lacks, as ranges of
  /// those runs ("1-3, 7"); empty when none.
  std::string missing_runs;
};

/// campaign.yaml's text (keys: scenario_file, scenario_sha256, runs_total, shard,
/// runs_finished, runs_failed, missing_runs).
std::string campaign_state_yaml(const CampaignState& state);
/// Reads DIR/campaign.yaml; throws std::invalid_argument naming the file and key.
CampaignState read_campaign_state(const std::string& dir);

/// summary.csv's header line (with its newline): run, controller, scenario, ... (docs).
const std::string& campaign_summary_header();

/// DIR's row files: summary.csv (when it exists), then the journals DIR/rows/*.csv by name.
std::vector<std::string> campaign_row_files(const std::string& dir);

/// Which runs of 0..runs_total-1 the row files hold (1) or not (0), streamed: for --resume. A
/// last line without its newline (a process killed mid-write) does not count. Throws
/// std::invalid_argument naming file and line for a header or row that is not a summary row
/// of this campaign.
std::vector<char> finished_runs(const std::vector<std::string>& files, std::size_t runs_total);

struct CampaignMerge {
  std::size_t rows = 0;     ///< Distinct runs written.
  std::size_t failed = 0;   ///< Of those, rows whose pass column is "fail".
  std::size_t missing = 0;  ///< Runs of the scope no file holds.
  /// Those runs as [first, last] ranges of the scope's runs, ascending.
  std::vector<std::pair<std::size_t, std::size_t>> missing_ranges;
};

struct CampaignMergeOptions {
  std::size_t runs_total = 0;
  std::string shard;  ///< The scope: "K/N" (its runs only), or empty for every run.
  /// A journal not in run order is sorted by a heap of this many rows into pieces (temporary
  /// files beside out_csv; one piece when its rows are out of order by less than this): the
  /// merge's memory is bounded by it, not by the number of rows.
  std::size_t sort_chunk_rows = 65536;
  /// At most this many files are read at once; more are merged in passes.
  std::size_t merge_fan_in = 64;
  /// Refuse (std::invalid_argument listing them, the output untouched) when runs of the scope
  /// are missing: `scenarios merge` of shards.
  bool missing_is_error = false;
};

/// Merges the row files into `out_csv` (header + every run's row once, in run order), streamed,
/// written atomically (the output may be one of the inputs). Throws std::invalid_argument
/// naming file and line for a malformed row or a run outside the scope, and naming both files
/// when one run has two different rows (two campaigns mixed up); std::runtime_error when the
/// output cannot be written. overwrite as datasets::write_file_atomically.
CampaignMerge merge_campaign_rows(const std::vector<std::string>& files, const std::string& out_csv,
                                  const CampaignMergeOptions& options, bool overwrite);

/// "1-3, 7": ranges of run numbers; at most `max_ranges`, then ", ... (N runs in all)".
std::string format_run_ranges(const std::vector<std::pair<std::size_t, std::size_t>>& ranges,
                              std::size_t runs, std::size_t max_ranges = 20);

/// "K/N" -> the run indices i < runs_total with i mod N == K - 1; throws std::invalid_argument
/// for anything but 1 <= K <= N.
std::vector<std::size_t> shard_runs(const std::string& shard, std::size_t runs_total);
/// Whether run i is in shard "K/N" (true for every run when shard is empty).
bool in_shard(const std::string& shard, std::size_t run);

}  // namespace flexid::studies
