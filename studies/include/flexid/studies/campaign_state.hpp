#pragma once
// A campaign's directory beyond summary.csv: OUT/campaign.yaml says which scenario file (by
// SHA-256) and which runs the rows are, so that shards (`scenarios run --shard K/N`) can be
// merged (`scenarios merge`) and an interrupted or failed campaign resumed (`--resume OUT`)
// into the same summary a single run gives, row for row (docs/scenarios.md, "Shards, merging,
// resuming").
#include <cstddef>
#include <string>
#include <vector>

namespace flexid::studies {

struct CampaignState {
  std::string scenario_file;    ///< As given on the command line.
  std::string scenario_sha256;  ///< Of the file's bytes: which campaign the rows belong to.
  std::size_t runs_total = 0;   ///< Of the whole campaign (scenario_run_count).
  std::string shard;            ///< "K/N", or empty for the whole campaign.
  /// ScenarioResult::run_index of summary.csv's rows, in row order.
  std::vector<std::size_t> finished_runs;
};

/// campaign.yaml's text (keys: scenario_file, scenario_sha256, runs_total, shard,
/// finished_runs).
std::string campaign_state_yaml(const CampaignState& state);
/// Reads DIR/campaign.yaml; throws std::invalid_argument naming the file and key.
CampaignState read_campaign_state(const std::string& dir);

/// One directory's rows: summary.csv's lines (header apart) keyed by campaign.yaml.
struct CampaignPart {
  std::string dir;
  CampaignState state;
  std::string header;
  std::vector<std::string> rows;  ///< Without the newline; rows[i] is run finished_runs[i].
};
/// Reads DIR/campaign.yaml and DIR/summary.csv; throws std::invalid_argument when they do not
/// agree (row count) or cannot be read.
CampaignPart read_campaign_part(const std::string& dir);
/// The same from memory (the rows of a run just finished): summary_csv as scenario_summary_csv
/// writes it.
CampaignPart campaign_part(const std::string& dir, const CampaignState& state,
                           const std::string& summary_csv);

struct MergedCampaign {
  CampaignState state;  ///< shard empty; finished_runs ascending.
  std::string summary_csv;
  std::vector<std::size_t> missing;  ///< Runs no part has, ascending.
  int failed = 0;                    ///< Rows whose pass column is "fail".
};
/// Rows of all parts in run order. Throws std::invalid_argument naming the directories when
/// the parts come from different scenario files (SHA-256) or campaign sizes, or hold the same
/// run with different rows.
MergedCampaign merge_campaign_parts(const std::vector<CampaignPart>& parts);

/// "K/N" -> the run indices i < runs_total with i mod N == K - 1; throws std::invalid_argument
/// for anything but 1 <= K <= N.
std::vector<std::size_t> shard_runs(const std::string& shard, std::size_t runs_total);

}  // namespace flexid::studies
