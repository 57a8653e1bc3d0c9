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
  struct Job {
    std::size_t c, s;
    int r;
    std::size_t index;
  };
  const std::size_t total = scenario_run_count(f);
  std::vector<char> selected(total, o.only_runs.empty() ? 1 : 0);
  for (const std::size_t i : o.only_runs) {
    if (i >= total) {
      throw std::invalid_argument("run " + std::to_string(i) + " is not in the campaign (" +
                                  std::to_string(total) + " runs: 0.." + std::to_string(total - 1) +
                                  ")");
    }
    selected[i] = 1;
  }
  std::vector<Job> jobs;
  std::size_t index = 0;
  for (std::size_t c = 0; c < f.controllers.size(); ++c) {
    for (std::size_t s = 0; s < f.scenarios.size(); ++s) {
      for (int r = 0; r < f.scenarios[s].repetitions; ++r, ++index) {
        if (selected[index]) jobs.push_back({c, s, r, index});
      }
    }
  }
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
  std::vector<ScenarioResult> results(jobs.size());
  std::atomic<std::size_t> next{0};
  std::vector<std::string> errors(jobs.size());
  std::vector<char> finished(jobs.size(), 0);
  std::mutex report_mutex;
  std::size_t finished_count = 0;
  const auto stopping = [&] { return o.stop_request && o.stop_request->load(); };
  auto worker = [&] {
    for (std::size_t i; !stopping() && (i = next.fetch_add(1)) < jobs.size();) {
      const Job& j = jobs[i];
      const Scenario& sc = f.scenarios[j.s];
      const Perturbation& p = sc.perturbation;
      ScenarioResult& res = results[i];
      res.run_index = j.index;
      res.controller = f.controllers[j.c].name;
      res.scenario = sc.name;
      res.repetition = j.r;
      res.seed = run_seed(f.seed, j.c, j.s, j.r);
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
                                        i == 0, res.status)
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
        finished[i] = 1;
        ++finished_count;
        if (o.on_result) o.on_result(res, finished_count, jobs.size());
      } catch (const std::exception& e) {
        errors[i] = res.controller + " x " + res.scenario + ": " + e.what();
      }
    }
  };
  // One device serves one session: udp runs go one at a time.
  const int max_jobs = on_backend && spec.kind == BackendSpec::Kind::kUdp ? 1 : o.jobs;
  const int threads = std::max(1, std::min<int>(max_jobs, static_cast<int>(jobs.size())));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (remove_log_dir) {
    std::error_code ignored;
    std::filesystem::remove_all(log_dir, ignored);
  }
  for (const auto& e : errors) {
    if (!e.empty()) throw std::invalid_argument(e);
  }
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

std::string scenario_summary_csv(const std::vector<ScenarioResult>& results) {
  std::ostringstream os;
  os.precision(9);
  os << "controller,scenario,repetition,seed,rms_error_m,peak_error_m,residual_vibration_m,"
        "peak_torque_Nm,settling_time_s,pass,failed,status\n";
  for (const auto& r : results) {
    std::string status = r.status;
    std::replace(status.begin(), status.end(), ',', ';');
    std::replace(status.begin(), status.end(), '\n', ' ');
    os << r.controller << ',' << r.scenario << ',' << r.repetition << ',' << r.seed << ','
       << r.rms_error_m << ',' << r.peak_error_m << ',' << r.residual_vibration_m << ','
       << r.peak_torque_n_m << ',' << r.settling_time_s << ',' << (r.pass ? "pass" : "fail") << ','
       << r.failed << ',' << status << '\n';
  }
  return os.str();
}

}  // namespace flexid::studies
