#include "flexid/studies/campaign_state.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <queue>
#include <random>
#include <sstream>
#include <stdexcept>

#include "flexid/datasets/output_file.hpp"
#include "flexid/datasets/yaml_io.hpp"

namespace flexid::studies {
namespace {

namespace fs = std::filesystem;

constexpr int kSummaryFields = 13;  // run, controller, ..., status
constexpr int kPassField = 10;      // 0-based

// The scope of a merge: every run, or shard K/N's runs (i mod N = K - 1).
struct Scope {
  std::size_t first = 0, step = 1;
  explicit Scope(const std::string& shard) {
    if (shard.empty()) return;
    const std::vector<std::size_t> probe = shard_runs(shard, 0);  // validates
    (void)probe;
    const auto slash = shard.find('/');
    first = std::stoul(shard.substr(0, slash)) - 1;
    step = std::stoul(shard.substr(slash + 1));
  }
  bool contains(std::size_t run) const { return run >= first && (run - first) % step == 0; }
  // The first run of the scope at or after x.
  std::size_t at_or_after(std::size_t x) const {
    if (x <= first) return first;
    return first + (x - first + step - 1) / step * step;
  }
};

// One row file read row by row: the header checked, each complete row's run number parsed. A
// last line without its newline (torn by a kill) ends the stream.
class RowStream {
 public:
  RowStream(const std::string& path, std::size_t runs_total)
      : path_(path), runs_total_(runs_total), in_(path, std::ios::binary) {
    if (!in_) throw std::invalid_argument(path + ": cannot be read");
    std::string header;
    if (!std::getline(in_, header) || in_.eof()) {
      done_ = true;  // empty, or the header torn: a journal killed at its first write
      return;
    }
    if (!header.empty() && header.back() == '\r') header.pop_back();
    const std::string& want = campaign_summary_header();
    if (header != want.substr(0, want.size() - 1)) {
      throw std::invalid_argument(path + ":1: expected the campaign summary header '" +
                                  want.substr(0, want.size() - 1) + "', found '" + header + "'");
    }
    line_ = 1;
  }
  /// Reads the next complete row; false at the end.
  bool next() {
    while (!done_) {
      if (!std::getline(in_, row_) || in_.eof()) {
        done_ = true;  // the end, or a torn last line
        return false;
      }
      ++line_;
      if (!row_.empty() && row_.back() == '\r') row_.pop_back();
      if (row_.empty()) continue;
      parse();
      return true;
    }
    return false;
  }
  std::size_t run() const { return run_; }
  const std::string& row() const { return row_; }
  const std::string& path() const { return path_; }
  std::size_t line() const { return line_; }
  std::string where() const { return path_ + ":" + std::to_string(line_); }
  bool failed() const {
    std::size_t at = 0;
    for (int field = 0; field < kPassField; ++field) at = row_.find(',', at) + 1;
    return row_.compare(at, 5, "fail,") == 0;
  }

 private:
  void parse() {
    if (std::count(row_.begin(), row_.end(), ',') != kSummaryFields - 1) {
      throw std::invalid_argument(where() + ": expected " + std::to_string(kSummaryFields) +
                                  " comma-separated fields (a summary row), found '" + row_ + "'");
    }
    const std::size_t comma = row_.find(',');
    std::size_t run = 0;
    bool digits = comma > 0 && comma <= 19;
    for (std::size_t i = 0; digits && i < comma; ++i) {
      digits = row_[i] >= '0' && row_[i] <= '9';
      run = run * 10 + static_cast<std::size_t>(row_[i] - '0');
    }
    if (!digits) {
      throw std::invalid_argument(where() + ", column 1 (run): expected a run number, found '" +
                                  row_.substr(0, comma) + "'");
    }
    if (run >= runs_total_) {
      throw std::invalid_argument(where() + ", column 1 (run): run " + std::to_string(run) +
                                  " is not one of the campaign's " + std::to_string(runs_total_) +
                                  " runs");
    }
    run_ = run;
  }

  std::string path_;
  std::size_t runs_total_;
  std::ifstream in_;
  std::string row_;
  std::size_t run_ = 0, line_ = 0;
  bool done_ = false;
};

// Temporary files of the merge (sorted pieces of a journal), removed however the merge ends.
struct TempFiles {
  std::vector<std::string> paths;
  ~TempFiles() {
    for (const auto& p : paths) {
      std::error_code ignored;
      fs::remove(p, ignored);
    }
  }
};

bool in_run_order(const std::string& path, std::size_t total) {
  RowStream s(path, total);
  std::size_t last = 0;
  for (bool first = true; s.next(); first = false) {
    if (!first && s.run() < last) return false;
    last = s.run();
  }
  return true;
}

// Scratch files of the merge, named so campaign_row_files never takes them for journals.
class ScratchNames {
 public:
  ScratchNames(fs::path dir, TempFiles& temps) : dir_(std::move(dir)), temps_(temps) {
    std::random_device rd;
    tag_ = std::to_string(rd());
  }
  std::string next() {
    const std::string p =
        (dir_ / (".merge-" + tag_ + "-" + std::to_string(count_++) + ".csv")).string();
    temps_.paths.push_back(p);
    return p;
  }

 private:
  fs::path dir_;
  TempFiles& temps_;
  std::string tag_;
  std::size_t count_ = 0;
};

// A journal not in run order as sorted pieces, by replacement selection with a heap of `chunk`
// rows: a journal whose rows are out of order by less than `chunk` (parallel runs finishing
// out of turn) becomes one piece; any journal becomes pieces of at least `chunk` rows.
std::vector<std::string> sorted_pieces(const std::string& path, std::size_t total,
                                       std::size_t chunk, ScratchNames& names) {
  RowStream s(path, total);
  struct Entry {
    std::size_t piece, run;
    std::string row;
    bool operator>(const Entry& o) const {
      return piece != o.piece ? piece > o.piece : run > o.run;
    }
  };
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap;
  std::vector<std::string> pieces;
  std::ofstream out;
  std::size_t piece = 0, last = 0;
  bool more = s.next();
  for (; more && heap.size() < std::max<std::size_t>(chunk, 1); more = s.next()) {
    heap.push({0, s.run(), s.row()});
  }
  while (!heap.empty()) {
    Entry e = heap.top();
    heap.pop();
    if (pieces.empty() || e.piece != piece) {
      if (out.is_open() && !out.flush()) throw std::runtime_error("cannot write " + pieces.back());
      out.close();
      piece = e.piece;
      pieces.push_back(names.next());
      // Scratch, removed after the merge: no need for the atomic writer's fsync.
      out.open(pieces.back(), std::ios::binary | std::ios::trunc);
      out << campaign_summary_header();
    }
    out << e.row << '\n';
    last = e.run;
    if (more) {
      // A row that sorts before what this piece already has waits for the next piece.
      heap.push({s.run() >= last ? piece : piece + 1, s.run(), s.row()});
      more = s.next();
    }
  }
  if (out.is_open() && !out.flush()) throw std::runtime_error("cannot write " + pieces.back());
  return pieces;
}

// The rows of files each in run order, merged: one row at a time, in run order.
class MergedRows {
 public:
  MergedRows(const std::vector<std::string>& inputs, std::size_t total) {
    for (const auto& f : inputs) {
      streams_.push_back(std::make_unique<RowStream>(f, total));
      if (streams_.back()->next()) heads_.emplace(streams_.back()->run(), streams_.size() - 1);
    }
  }
  /// The stream whose current row comes next, or nullptr at the end.
  RowStream* top() const { return heads_.empty() ? nullptr : streams_[heads_.top().second].get(); }
  /// Past top()'s row.
  void advance() {
    const std::size_t i = heads_.top().second;
    heads_.pop();
    if (streams_[i]->next()) heads_.emplace(streams_[i]->run(), i);
  }

 private:
  std::vector<std::unique_ptr<RowStream>> streams_;
  using Head = std::pair<std::size_t, std::size_t>;  // run, stream
  std::priority_queue<Head, std::vector<Head>, std::greater<>> heads_;
};

// Sorted files merged into one sorted file, duplicates kept (they are judged in the last pass).
std::string merge_pass(const std::vector<std::string>& inputs, std::size_t total,
                       ScratchNames& names) {
  MergedRows rows(inputs, total);
  const std::string path = names.next();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << campaign_summary_header();
  for (RowStream* s; (s = rows.top()) != nullptr; rows.advance()) out << s->row() << '\n';
  if (!out.flush()) throw std::runtime_error("cannot write " + path);
  return path;
}

std::string size_text(std::size_t n) { return std::to_string(n); }

}  // namespace

const std::string& campaign_summary_header() {
  static const std::string h =
      "run,controller,scenario,repetition,seed,rms_error_m,peak_error_m,residual_vibration_m,"
      "peak_torque_Nm,settling_time_s,pass,failed,status\n";
  return h;
}

std::string campaign_state_yaml(const CampaignState& s) {
  datasets::YamlWriter w;
  w.write("scenario_file", s.scenario_file);
  w.write("scenario_sha256", s.scenario_sha256);
  w.write("runs_total", static_cast<int>(s.runs_total));
  w.write("shard", s.shard);
  w.write("runs_finished", static_cast<int>(s.runs_finished));
  w.write("runs_failed", static_cast<int>(s.runs_failed));
  w.write("missing_runs", s.missing_runs);
  return w.str();
}

CampaignState read_campaign_state(const std::string& dir) {
  const std::string path = (fs::path(dir) / "campaign.yaml").string();
  if (!fs::exists(path)) {
    throw std::invalid_argument(dir +
                                ": no campaign.yaml (not the --out of `flexid scenarios run`)");
  }
  const datasets::YamlReader y = datasets::YamlReader::open(path);
  const auto count = [&](const char* key) -> std::size_t {
    if (!y.has(key)) return 0;
    const double v = y.number(key);
    if (!(v >= 0 && v < 1e15 && v == static_cast<double>(static_cast<std::size_t>(v)))) {
      throw std::invalid_argument(y.where(key) + ": expected a whole number of runs");
    }
    return static_cast<std::size_t>(v);
  };
  CampaignState s;
  s.scenario_file = y.text("scenario_file");
  s.scenario_sha256 = y.text("scenario_sha256");
  if (!y.has("runs_total")) throw std::invalid_argument(path + ": missing key runs_total");
  s.runs_total = count("runs_total");
  s.shard = y.has("shard") ? y.text("shard") : "";
  if (!s.shard.empty()) {
    try {
      (void)shard_runs(s.shard, 0);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(y.where("shard") + ": " + e.what());
    }
  }
  s.runs_finished = count("runs_finished");
  s.runs_failed = count("runs_failed");
  s.missing_runs = y.has("missing_runs") ? y.text("missing_runs") : "";
  return s;
}

std::vector<std::string> campaign_row_files(const std::string& dir) {
  std::vector<std::string> files;
  const fs::path summary = fs::path(dir) / "summary.csv";
  if (fs::exists(summary)) files.push_back(summary.string());
  const fs::path rows = fs::path(dir) / "rows";
  if (fs::is_directory(rows)) {
    std::vector<std::string> journals;
    for (const auto& e : fs::directory_iterator(rows)) {
      if (e.is_regular_file() && e.path().extension() == ".csv" &&
          e.path().filename().string()[0] != '.') {
        journals.push_back(e.path().string());
      }
    }
    std::sort(journals.begin(), journals.end());
    files.insert(files.end(), journals.begin(), journals.end());
  }
  return files;
}

std::vector<char> finished_runs(const std::vector<std::string>& files, std::size_t runs_total) {
  std::vector<char> done(runs_total, 0);
  for (const auto& f : files) {
    RowStream s(f, runs_total);
    while (s.next()) done[s.run()] = 1;
  }
  return done;
}

CampaignMerge merge_campaign_rows(const std::vector<std::string>& files, const std::string& out_csv,
                                  const CampaignMergeOptions& o, bool overwrite) {
  const Scope scope(o.shard);
  const std::size_t total = o.runs_total;
  const fs::path out_dir =
      fs::path(out_csv).has_parent_path() ? fs::path(out_csv).parent_path() : fs::path(".");
  // Every input as a stream in run order: files already in order as they are, the others
  // (journals of parallel runs finish out of order) sorted in pieces.
  TempFiles temps;
  ScratchNames names(out_dir, temps);
  std::vector<std::string> inputs;
  for (const auto& f : files) {
    if (in_run_order(f, total)) {
      inputs.push_back(f);
    } else {
      const auto pieces = sorted_pieces(f, total, o.sort_chunk_rows, names);
      inputs.insert(inputs.end(), pieces.begin(), pieces.end());
    }
  }
  // At most fan_in files open at once (memory and descriptors do not grow with the inputs):
  // groups merged into scratch files until few enough remain.
  const std::size_t fan_in = std::max<std::size_t>(o.merge_fan_in, 2);
  while (inputs.size() > fan_in) {
    std::vector<std::string> merged;
    for (std::size_t i = 0; i < inputs.size(); i += fan_in) {
      const std::vector<std::string> group(
          inputs.begin() + static_cast<std::ptrdiff_t>(i),
          inputs.begin() + static_cast<std::ptrdiff_t>(std::min(i + fan_in, inputs.size())));
      merged.push_back(group.size() == 1 ? group.front() : merge_pass(group, total, names));
    }
    inputs = std::move(merged);
  }
  std::optional<MergedRows> rows(std::in_place, inputs, total);
  datasets::AtomicFileWriter out(out_csv, overwrite);
  std::string buffer = campaign_summary_header();
  CampaignMerge m;
  std::size_t expect = scope.at_or_after(0);  // the next run of the scope not yet written
  bool any = false;
  std::size_t last_run = 0;
  std::string last_row, last_where;
  for (RowStream* s; (s = rows->top()) != nullptr; rows->advance()) {
    const std::size_t run = s->run();
    if (any && run == last_run) {
      if (s->row() != last_row) {
        throw std::invalid_argument("run " + std::to_string(run) + " differs between " +
                                    last_where + " and " + s->where() +
                                    " (rows of two campaigns mixed up?)");
      }
      continue;
    }
    if (!scope.contains(run)) {
      throw std::invalid_argument(s->where() + ": run " + std::to_string(run) +
                                  " is not in shard " + o.shard);
    }
    if (expect < run) {
      m.missing_ranges.emplace_back(expect, run - scope.step);
      m.missing += (run - expect) / scope.step;
    }
    expect = run + scope.step;
    buffer += s->row();
    buffer += '\n';
    ++m.rows;
    m.failed += s->failed();
    any = true;
    last_run = run;
    last_row = s->row();
    last_where = s->where();
    if (buffer.size() > (1u << 20)) {
      out.write(buffer);
      buffer.clear();
    }
  }
  if (expect < total) {
    const std::size_t last = expect + (total - 1 - expect) / scope.step * scope.step;
    m.missing_ranges.emplace_back(expect, last);
    m.missing += (last - expect) / scope.step + 1;
  }
  if (o.missing_is_error && m.missing > 0) {
    throw std::invalid_argument(std::to_string(m.missing) + " of " + std::to_string(total) +
                                " run(s) are in none of the directories: run " +
                                format_run_ranges(m.missing_ranges, m.missing));
  }
  out.write(buffer);
  rows.reset();  // every input closed before the output replaces one of them
  out.commit();
  return m;
}

std::string format_run_ranges(const std::vector<std::pair<std::size_t, std::size_t>>& ranges,
                              std::size_t runs, std::size_t max_ranges) {
  std::string s;
  for (std::size_t i = 0; i < ranges.size() && i < max_ranges; ++i) {
    if (!s.empty()) s += ", ";
    s += size_text(ranges[i].first);
    if (ranges[i].second != ranges[i].first) {
      s += '-';
      s += size_text(ranges[i].second);
    }
  }
  if (ranges.size() > max_ranges) s += ", ... (" + size_text(runs) + " runs in all)";
  return s;
}

std::vector<std::size_t> shard_runs(const std::string& shard, std::size_t runs_total) {
  const auto slash = shard.find('/');
  std::size_t k = 0, n = 0;
  try {
    std::size_t used = 0;
    if (slash == std::string::npos) throw std::invalid_argument("");
    k = std::stoul(shard.substr(0, slash), &used);
    if (used != slash || shard[0] == '-' || shard[0] == '+') throw std::invalid_argument("");
    n = std::stoul(shard.substr(slash + 1), &used);
    if (used != shard.size() - slash - 1 || shard[slash + 1] == '-') {
      throw std::invalid_argument("");
    }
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

bool in_shard(const std::string& shard, std::size_t run) { return Scope(shard).contains(run); }

}  // namespace flexid::studies
