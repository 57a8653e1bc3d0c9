// The campaign: every controller x scenario x repetition, in parallel or one device at a time,
// and its summary table.
#include "flexid/studies/campaign.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "flexid/control/closed_loop.hpp"
#include "flexid/studies/campaign_state.hpp"
#include "internal.hpp"

namespace flexid::studies {
namespace {

using namespace detail;
using rig::BackendSpec;
using rig::parse_backend_spec;

// splitmix64: independent, well-mixed seeds from (file seed, controller, scenario, repetition).
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
std::uint64_t run_seed(std::uint64_t seed, std::size_t c, std::size_t s, int r) {
  return mix(mix(mix(mix(seed) ^ c) ^ (s + 0x1000)) ^ static_cast<std::uint64_t>(r + 0x100000));
}

}  // namespace

std::vector<ScenarioResult> run_scenarios(const ScenarioFile& file, const ScenarioRunOptions& o) {
  ScenarioFile with_integrator;
  if (o.integrator && *o.integrator != file.integrator) {
    with_integrator = file;
    with_integrator.integrator = *o.integrator;
  }
  const ScenarioFile& f = o.integrator && *o.integrator != file.integrator ? with_integrator : file;
  const std::size_t total = scenario_run_count(f);
  // The runs to make as one flag per run of the campaign (not a list of jobs): a million-run
  // campaign costs a megabyte here. Run i is (controller, scenario, repetition) by arithmetic.
  std::vector<char> selected(total, o.only_runs.empty() ? 1 : 0);
  for (const std::size_t i : o.only_runs) {
    if (i >= total) {
      throw std::invalid_argument("run " + std::to_string(i) + " is not in the campaign (" +
                                  std::to_string(total) + " runs: 0.." + std::to_string(total - 1) +
                                  ")");
    }
    selected[i] = 1;
  }
  const std::size_t job_count =
      static_cast<std::size_t>(std::count(selected.begin(), selected.end(), 1));
  std::vector<std::size_t> first_of_scenario(f.scenarios.size() + 1, 0);
  for (std::size_t s = 0; s < f.scenarios.size(); ++s) {
    first_of_scenario[s + 1] =
        first_of_scenario[s] + static_cast<std::size_t>(f.scenarios[s].repetitions);
  }
  const std::size_t per_controller = first_of_scenario.back();
  struct Job {
    std::size_t c, s;
    int r;
    std::size_t index;
  };
  const auto job_of = [&](std::size_t index) {
    Job j{index / per_controller, 0, 0, index};
    const std::size_t within = index % per_controller;
    j.s = static_cast<std::size_t>(
        std::upper_bound(first_of_scenario.begin(), first_of_scenario.end(), within) -
        first_of_scenario.begin() - 1);
    j.r = static_cast<int>(within - first_of_scenario[j.s]);
    return j;
  };
  const model::PhysicalParams plant_params = model::preset(f.plant_preset);
  // Backend runs: everything that cannot work is said before the first run.
  const bool on_backend = !o.backend.empty();
  BackendSpec spec;
  std::filesystem::path log_dir;
  bool remove_log_dir = false;
  if (on_backend) {
    spec = parse_backend_spec(o.backend);
    if (spec.kind == BackendSpec::Kind::kReplay) {
      throw std::invalid_argument(
          "backend " + o.backend +
          ": scenarios need a rig to act on (sim, sim:fast or "
          "udp://HOST:PORT), a replayed log cannot respond to a controller");
    }
    if (spec.kind == BackendSpec::Kind::kUdp) {
      for (const auto& sc : f.scenarios) {
        if (!sc.perturbation.parameter_spread.empty()) {
          throw std::invalid_argument("scenarios." + sc.name + ".parameter_spread: needs the " +
                                      "simulated rig (backend sim or sim:fast), not " + o.backend);
        }
      }
    }
    if (o.log_dir.empty()) {
      log_dir = std::filesystem::temp_directory_path() /
                ("flexid-scenarios-" + std::to_string(::getpid()) + "-" +
                 std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
      remove_log_dir = true;
    } else {
      log_dir = o.log_dir;
    }
    std::filesystem::create_directories(log_dir);
  }
  // Nominal designs first (also checks that every controller can be designed before running).
  std::vector<std::shared_ptr<const control::Controller>> nominal(f.controllers.size());
  const model::LinearModel nominal_model = design_model(f, 1.0);
  for (std::size_t c = 0; c < f.controllers.size(); ++c) {
    try {
      nominal[c] = design(f, f.controllers[c], nominal_model);
    } catch (const std::exception& e) {
      throw std::invalid_argument("controllers." + f.controllers[c].name +
                                  ": cannot design: " + e.what());
    }
  }
  // Results in run order when kept; else each lives in its worker until on_result has it.
  std::vector<ScenarioResult> results(o.keep_results ? job_count : 0);
  std::vector<char> finished(o.keep_results ? job_count : 0, 0);
  std::string first_error;
  std::mutex report_mutex, dispatch_mutex;
  std::size_t finished_count = 0;
  // The next run: its index and its slot in results, taken together so that slots follow run
  // order.
  std::size_t next_index = 0, next_slot = 0;
  const auto take = [&](std::size_t& index, std::size_t& slot) {
    const std::lock_guard<std::mutex> lock(dispatch_mutex);
    while (next_index < total && !selected[next_index]) ++next_index;
    if (next_index >= total) return false;
    index = next_index++;
    slot = next_slot++;
    return true;
  };
  std::atomic<bool> first_run_started{false};
  const auto stopping = [&] { return o.stop_request && o.stop_request->load(); };
  auto worker = [&] {
    ScenarioResult local;
    for (std::size_t index = 0, slot = 0; !stopping() && take(index, slot);) {
      const Job j = job_of(index);
      const Scenario& sc = f.scenarios[j.s];
      const Perturbation& p = sc.perturbation;
      ScenarioResult& res = o.keep_results ? results[slot] : local;
      res = ScenarioResult{};
      res.run_index = j.index;
      res.controller = f.controllers[j.c].name;
      res.scenario = sc.name;
      res.repetition = j.r;
      res.seed = run_seed(f.seed, j.c, j.s, j.r);
      const bool first_run = !first_run_started.exchange(true);
      try {
        std::shared_ptr<const control::Controller> ctrl = nominal[j.c];
        if (p.numerator_scale != 1.0) {
          ctrl = design(f, f.controllers[j.c], design_model(f, p.numerator_scale));
        }
        model::PhysicalParams rig = plant_params;
        std::mt19937_64 prng(mix(res.seed ^ 0x5eed));
        std::normal_distribution<double> gauss(0.0, 1.0);
        for (const auto& [name, rel] : p.parameter_spread) {  // std::map: fixed order
          for (const auto& [member_name, member] : spread_members()) {
            if (member_name == name) rig.*member *= std::max(0.05, 1.0 + rel * gauss(prng));
          }
        }
        NoiseScales noise;
        if (p.measurement_noise_fraction > 0.0) {
          // "1 % of the maximum" of each signal: the maxima of the unperturbed run.
          std::string nominal_status;
          Perturbation clean;
          const Eigen::MatrixXd ref_log =
              simulate(f, *ctrl, plant_params, clean, {}, res.seed, nominal_status);
          const double frac = p.measurement_noise_fraction;
          noise.joint_rad = frac * ref_log.col(5).cwiseAbs().maxCoeff();
          noise.torque_n_m = frac * ref_log.col(3).cwiseAbs().maxCoeff();
          // Gauges: curvature scales with the deflection; the simulator gives it directly.
          const double peak_deflection = ref_log.col(4).cwiseAbs().maxCoeff();
          const double l = plant_params.beam_length_m;
          for (int g = 0; g < 3; ++g) {
            // Static-shape estimate: nu'' ~ 3 nu(L) (L - s) / L^3 for a tip-loaded cantilever.
            const double s = g < static_cast<int>(plant_params.gauge_positions_m.size())
                                 ? plant_params.gauge_positions_m[g]
                                 : 0.0;
            noise.gauge_per_m[g] = frac * 3.0 * peak_deflection * (l - s) / (l * l * l);
          }
        }
        const Eigen::MatrixXd log =
            on_backend ? run_on_backend(f, ctrl, rig, p, noise, res.seed, spec, o,
                                        (log_dir / (res.controller + "-" + res.scenario + "-" +
                                                    std::to_string(res.repetition) + ".csv"))
                                            .string(),
                                        first_run, res.status)
                       : simulate(f, *ctrl, rig, p, noise, res.seed, res.status);
        // The one metrics definition (control/closed_loop.hpp), residual vibration after tf.
        control::ClosedLoopMetricsOptions mo;
        mo.sample_period_s = ctrl->sample_period_s();
        mo.motion_end_s = f.task.tf_s;
        mo.settle_band_m = f.settle_band_m;
        const control::ClosedLoopMetrics m = control::closed_loop_metrics(log, mo);
        res.rms_error_m = m.rms_error_m;
        res.peak_error_m = m.peak_error_m;
        res.residual_vibration_m = m.residual_vibration_m;
        res.peak_torque_n_m = m.peak_torque_n_m;
        res.settling_time_s = m.settling_time_s;
        std::vector<std::string> failed;
        if (res.status != "ok") failed.push_back("fault");
        if (!(res.rms_error_m <= f.limits.rms_error_m)) failed.push_back("rms_error_m");
        if (!(res.peak_error_m <= f.limits.peak_error_m)) failed.push_back("peak_error_m");
        if (!(res.residual_vibration_m <= f.limits.residual_vibration_m)) {
          failed.push_back("residual_vibration_m");
        }
        if (!(res.peak_torque_n_m <= f.limits.peak_torque_n_m)) failed.push_back("peak_torque_Nm");
        if (!(res.settling_time_s <= f.limits.settling_time_s)) failed.push_back("settling_time_s");
        res.pass = failed.empty();
        for (const auto& s : failed) res.failed += (res.failed.empty() ? "" : ";") + s;
        if (o.keep_logs) res.log = log;
        if (res.status == "interrupted") continue;  // a backend run cut short by the stop
        const std::lock_guard<std::mutex> lock(report_mutex);
        if (o.keep_results) finished[slot] = 1;
        ++finished_count;
        if (o.on_result) o.on_result(res, finished_count, job_count);
      } catch (const std::exception& e) {
        const std::string what = res.controller + " x " + res.scenario + " #" +
                                 std::to_string(res.repetition) + " (run " +
                                 std::to_string(res.run_index) + "): " + e.what();
        const std::lock_guard<std::mutex> lock(report_mutex);
        if (o.on_error) {
          o.on_error(res.run_index, what);
        } else if (first_error.empty()) {
          first_error = what;
        }
      }
    }
  };
  // One device serves one session: udp runs go one at a time.
  const int max_jobs = on_backend && spec.kind == BackendSpec::Kind::kUdp ? 1 : o.jobs;
  const int threads = std::max(1, static_cast<int>(std::min<std::size_t>(
                                      static_cast<std::size_t>(std::max(1, max_jobs)), job_count)));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (remove_log_dir) {
    std::error_code ignored;
    std::filesystem::remove_all(log_dir, ignored);
  }
  if (!first_error.empty()) throw std::invalid_argument(first_error);
  if (!o.keep_results) return {};
  if (finished_count < results.size()) {
    std::vector<ScenarioResult> done;
    for (std::size_t i = 0; i < results.size(); ++i) {
      if (finished[i]) done.push_back(std::move(results[i]));
    }
    return done;
  }
  return results;
}

std::size_t scenario_run_count(const ScenarioFile& file) {
  std::size_t per_controller = 0;
  for (const auto& s : file.scenarios) per_controller += static_cast<std::size_t>(s.repetitions);
  return per_controller * file.controllers.size();
}

std::string scenario_summary_row(const ScenarioResult& r) {
  std::ostringstream os;
  os.precision(9);
  std::string status = r.status;
  std::replace(status.begin(), status.end(), ',', ';');
  std::replace(status.begin(), status.end(), '\n', ' ');
  os << r.run_index << ',' << r.controller << ',' << r.scenario << ',' << r.repetition << ','
     << r.seed << ',' << r.rms_error_m << ',' << r.peak_error_m << ',' << r.residual_vibration_m
     << ',' << r.peak_torque_n_m << ',' << r.settling_time_s << ',' << (r.pass ? "pass" : "fail")
     << ',' << r.failed << ',' << status << '\n';
  return os.str();
}

std::string scenario_summary_csv(const std::vector<ScenarioResult>& results) {
  std::string csv = campaign_summary_header();
  for (const auto& r : results) csv += scenario_summary_row(r);
  return csv;
}

}  // namespace flexid::studies
