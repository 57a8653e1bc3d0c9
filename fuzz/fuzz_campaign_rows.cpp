// libFuzzer target for campaign row files (studies/campaign_state.hpp: summary.csv and the
// journals of OUT/rows, which a killed process may leave torn): arbitrary bytes, split into two
// files at the first byte's position, through finished_runs and merge_campaign_rows. Bad input
// must end in a std::exception; what merges must be one row per run, in run order, within the
// campaign, and with the missing runs every run of the scope.
// studies/src/campaign_state.cpp is compiled in (instrumented); the rest of flexid is linked.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "flexid/studies/campaign_state.hpp"

namespace {
const std::filesystem::path& scratch() {
  static const std::filesystem::path d = [] {
    const auto p = std::filesystem::temp_directory_path() /
                   ("flexid-fuzz-campaign-" + std::to_string(getpid()));
    std::filesystem::create_directories(p);
    return p;
  }();
  return d;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2 || size > (1 << 16)) return 0;
  const std::size_t total = 1 + data[0] % 64;  // the campaign's runs
  const std::size_t cut = 2 + data[1] % (size - 1);
  const std::string text(reinterpret_cast<const char*>(data) + 2, size - 2);
  const std::string a = (scratch() / "a.csv").string(), b = (scratch() / "b.csv").string();
  const std::string out = (scratch() / "summary.csv").string();
  std::ofstream(a, std::ios::binary) << text.substr(0, std::min(cut - 2, text.size()));
  std::ofstream(b, std::ios::binary) << text.substr(std::min(cut - 2, text.size()));
  flexid::studies::CampaignMergeOptions o;
  o.runs_total = total;
  o.sort_chunk_rows = 3;  // the replacement selection and the merge passes, on small inputs
  o.merge_fan_in = 2;
  flexid::studies::CampaignMerge m;
  std::vector<char> done;
  try {
    done = flexid::studies::finished_runs({a, b}, total);
    m = flexid::studies::merge_campaign_rows({a, b}, out, o, true);
  } catch (const std::exception&) {
    return 0;
  }
  std::size_t finished = 0;
  for (const char d : done) finished += d;
  if (m.rows != finished || m.rows + m.missing != total) std::abort();
  std::ifstream in(out);
  std::string line;
  std::getline(in, line);
  if (line + "\n" != flexid::studies::campaign_summary_header()) std::abort();
  long last = -1;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    const long run = std::stol(line.substr(0, line.find(',')));
    if (run <= last || run >= static_cast<long>(total) || !done[static_cast<std::size_t>(run)]) {
      std::abort();
    }
    last = run;
    ++rows;
  }
  if (rows != m.rows) std::abort();
  // The scratch pieces are gone: only the two inputs and the output remain.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(scratch())) ++files;
  if (files != 3) std::abort();
  return 0;
}
