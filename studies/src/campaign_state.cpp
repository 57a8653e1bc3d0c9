#include "flexid/studies/campaign_state.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/yaml_io.hpp"

namespace flexid::studies {
namespace {

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    if (!l.empty()) lines.push_back(l);
  }
  return lines;
}

// The pass column (10th) of a summary row.
bool row_failed(const std::string& row) {
  std::size_t at = 0;
  for (int field = 0; field < 9; ++field) {
    at = row.find(',', at);
    if (at == std::string::npos) return false;
    ++at;
  }
  return row.compare(at, 5, "fail,") == 0;
}

}  // namespace

std::string campaign_state_yaml(const CampaignState& s) {
  datasets::YamlWriter w;
  w.write("scenario_file", s.scenario_file);
  w.write("scenario_sha256", s.scenario_sha256);
  w.write("runs_total", static_cast<double>(s.runs_total));
  w.write("shard", s.shard);
  std::vector<double> runs(s.finished_runs.begin(), s.finished_runs.end());
  w.write("finished_runs", runs);
  return w.str();
}

CampaignState read_campaign_state(const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / "campaign.yaml").string();
  if (!std::filesystem::exists(path)) {
    throw std::invalid_argument(dir +
                                ": no campaign.yaml (not the --out of `flexid scenarios run`)");
  }
  const datasets::YamlReader y = datasets::YamlReader::open(path);
  CampaignState s;
  s.scenario_file = y.text("scenario_file");
  s.scenario_sha256 = y.text("scenario_sha256");
  const double total = y.number("runs_total");
  if (!(total >= 0 && total == static_cast<double>(static_cast<std::size_t>(total)))) {
    throw std::invalid_argument(y.where("runs_total") + ": expected a whole number of runs");
  }
  s.runs_total = static_cast<std::size_t>(total);
  s.shard = y.has("shard") ? y.text("shard") : "";
  for (const double r :
       y.has("finished_runs") ? y.numbers("finished_runs") : std::vector<double>{}) {
    if (!(r >= 0 && r < total && r == static_cast<double>(static_cast<std::size_t>(r)))) {
      throw std::invalid_argument(y.where("finished_runs") + ": run " + std::to_string(r) +
                                  " is not one of the campaign's " + std::to_string(s.runs_total) +
                                  " runs");
    }
    s.finished_runs.push_back(static_cast<std::size_t>(r));
  }
  return s;
}

CampaignPart campaign_part(const std::string& dir, const CampaignState& state,
                           const std::string& summary_csv) {
  CampaignPart p;
  p.dir = dir;
  p.state = state;
  std::vector<std::string> lines = lines_of(summary_csv);
  if (lines.empty()) throw std::invalid_argument(dir + "/summary.csv: empty (no header)");
  p.header = lines.front();
  p.rows.assign(lines.begin() + 1, lines.end());
  if (p.rows.size() != state.finished_runs.size()) {
    throw std::invalid_argument(dir + ": summary.csv has " + std::to_string(p.rows.size()) +
                                " rows but campaign.yaml lists " +
                                std::to_string(state.finished_runs.size()) + " finished runs");
  }
  return p;
}

CampaignPart read_campaign_part(const std::string& dir) {
  const CampaignState s = read_campaign_state(dir);
  std::ifstream f(std::filesystem::path(dir) / "summary.csv", std::ios::binary);
  if (!f) throw std::invalid_argument(dir + ": no summary.csv");
  std::ostringstream text;
  text << f.rdbuf();
  return campaign_part(dir, s, text.str());
}

MergedCampaign merge_campaign_parts(const std::vector<CampaignPart>& parts) {
  if (parts.empty()) throw std::invalid_argument("merge: no campaign directories given");
  const CampaignPart& first = parts.front();
  MergedCampaign m;
  m.state = first.state;
  m.state.shard.clear();
  m.state.finished_runs.clear();
  std::map<std::size_t, std::pair<const std::string*, const std::string*>> rows;  // row, dir
  for (const CampaignPart& p : parts) {
    if (p.state.scenario_sha256 != first.state.scenario_sha256) {
      throw std::invalid_argument(
          p.dir + ": a shard of another scenario file (sha256 " + p.state.scenario_sha256 + ", " +
          p.state.scenario_file + ") than " + first.dir + " (sha256 " +
          first.state.scenario_sha256 + ", " + first.state.scenario_file + ")");
    }
    if (p.state.runs_total != first.state.runs_total) {
      throw std::invalid_argument(p.dir + ": " + std::to_string(p.state.runs_total) +
                                  " runs in all, " + first.dir + ": " +
                                  std::to_string(first.state.runs_total));
    }
    if (p.header != first.header) {
      throw std::invalid_argument(p.dir + "/summary.csv: another header than " + first.dir);
    }
    for (std::size_t i = 0; i < p.rows.size(); ++i) {
      const std::size_t run = p.state.finished_runs[i];
      const auto [it, inserted] = rows.emplace(run, std::make_pair(&p.rows[i], &p.dir));
      if (!inserted && *it->second.first != p.rows[i]) {
        throw std::invalid_argument("run " + std::to_string(run) + " differs between " +
                                    *it->second.second + " and " + p.dir);
      }
    }
  }
  std::ostringstream csv;
  csv << first.header << "\n";
  for (std::size_t run = 0; run < m.state.runs_total; ++run) {
    const auto it = rows.find(run);
    if (it == rows.end()) {
      m.missing.push_back(run);
      continue;
    }
    csv << *it->second.first << "\n";
    m.state.finished_runs.push_back(run);
    m.failed += row_failed(*it->second.first);
  }
  m.summary_csv = csv.str();
  return m;
}

std::vector<std::size_t> shard_runs(const std::string& shard, std::size_t runs_total) {
  const auto slash = shard.find('/');
  std::size_t k = 0, n = 0;
  try {
    std::size_t used = 0;
    if (slash == std::string::npos) throw std::invalid_argument("");
    k = std::stoul(shard.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("");
    n = std::stoul(shard.substr(slash + 1), &used);
    if (used != shard.size() - slash - 1) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw std::invalid_argument("--shard '" + shard + "': expected K/N with 1 <= K <= N");
  }
  if (!(k >= 1 && k <= n)) {
    throw std::invalid_argument("--shard '" + shard + "': expected K/N with 1 <= K <= N");
  }
  std::vector<std::size_t> runs;
  for (std::size_t i = k - 1; i < runs_total; i += n) runs.push_back(i);
  return runs;
}

}  // namespace flexid::studies
