// flexid rig run / rig excite: run a controller or an identification experiment on a rig
// backend (sim, udp://HOST:PORT, replay:LOG) through the real-time loop (rig/loop.hpp).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>

#include "command.hpp"
#include "flexid/datasets/excitation.hpp"
#include "flexid/datasets/mcap.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/datasets/sha256.hpp"
#include "flexid/live/server.hpp"
#include "flexid/live/topics.hpp"
#include "flexid/rig/backend_factory.hpp"
#include "flexid/rig/excitation_check.hpp"
#include "flexid/rig/key_file.hpp"
#include "flexid/rig/loop.hpp"
#include "flexid/rig/replay_backend.hpp"
#include "flexid/rig/sim_backend.hpp"
#include "flexid/rig/udp_backend.hpp"
#include "interrupt.hpp"
#include "link_options.hpp"
#include "log_options.hpp"
#include "option_checks.hpp"
#include "output.hpp"
#include "safety_options.hpp"

namespace flexid::cli {
namespace {

struct RigArgs {
  std::string backend = "sim";
  std::string controller;  // run
  std::string input;       // excite
  double duration_s = 10.0;
  bool live_rls = false;
  std::string out;
  bool force = false;
  std::string preset{model::kDefaultPreset};
  std::string params_file;
  double period_s = 1e-3;
  rig::SafetyLimits limits;
  int calibration_samples = 200;
  bool no_realtime = false;
  double gauge_noise = 0.0;
  std::string rls_model;
  LogOptions replay_log;  ///< replay:LOG from another tool: --map, --ts, --columns, --skip-lines.
  LinkArgs link;
  double platform_check_s = 1.0;
  std::string integrator;              ///< sim backends; empty: model::kDefaultIntegrator
  bool skip_excitation_check = false;  // excite
  std::string serve;                   ///< Live view address (HOST:PORT); empty: none.
  bool serve_public = false;
  std::string mcap;                       ///< MCAP recording of the live topics; empty: none.
  std::string mcap_compression = "zstd";  ///< MCAP chunk compression: zstd or none.
};

std::unique_ptr<rig::Backend> make_backend(const RigArgs& a, const model::PhysicalParams& p) {
  const rig::BackendSpec spec = rig::parse_backend_spec(a.backend);
  rig::BackendOptions o;
  o.period_s = a.period_s;
  o.sim.params = p;
  o.sim.simulator.method =
      a.integrator.empty() ? model::kDefaultIntegrator : model::parse_integrator(a.integrator);
  o.sim.gauge_noise_std = a.gauge_noise;
  if (spec.kind == rig::BackendSpec::Kind::kUdp) apply_link_options(a.link, o.udp, "flexid rig");
  if (spec.kind == rig::BackendSpec::Kind::kReplay) o.replay_import = import_options(a.replay_log);
  std::unique_ptr<rig::Backend> b = rig::make_backend(spec, o);
  if (spec.kind == rig::BackendSpec::Kind::kUdp) {
    const auto& u = static_cast<const rig::UdpBackend&>(*b);
    progress() << "flexid rig: " << u.describe() << ", protocol " << u.protocol_description()
               << (u.key_id().empty() ? "" : ", key id " + u.key_id()) << "\n";
  }
  return b;
}

// Before the arm moves: the excitation against the supervisor's limits (rig/excitation_check.hpp).
void preflight_excitation(const RigArgs& a, const datasets::Excitation& e,
                          const model::PhysicalParams& p, double ts) {
  const std::string lines = datasets::describe_multisine(e);
  if (!lines.empty()) progress() << "flexid rig: multisine, " << lines << "\n";
  rig::ExcitationCheckOptions o;
  o.sample_period_s = ts;
  o.duration_s = a.duration_s > 0.0 ? a.duration_s : o.max_duration_s;
  const rig::ExcitationCheck c = rig::check_excitation(e, p, a.limits, o);
  char line[256];
  std::snprintf(line, sizeof line,
                "flexid rig: excitation check: peak %s %.4g, predicted peak torque %.4g N m, tip "
                "deflection %.4g m (limits %.4g N m, %.4g m)\n",
                c.joint_reference ? "reference [rad]" : "torque [N m]", c.peak_command,
                c.predicted_peak_torque_n_m, c.predicted_peak_tip_deflection_m,
                a.limits.torque_limit_n_m, a.limits.tip_deflection_limit_m);
  progress() << line;
  summary()["excitation_check"] = {
      {"peak_command", c.peak_command},
      {"predicted_peak_torque_Nm", c.predicted_peak_torque_n_m},
      {"predicted_peak_tip_deflection_m", c.predicted_peak_tip_deflection_m},
      {"predicted_joint_range_rad", {c.predicted_joint_min_rad, c.predicted_joint_max_rad}},
      {"violations", c.violations},
      {"skipped", a.skip_excitation_check}};
  for (const auto& w : c.warnings) warn("rig", w);
  if (c.violations.empty()) return;
  std::string text;
  for (const auto& v : c.violations) text += (text.empty() ? "" : "; ") + v;
  if (a.skip_excitation_check) {
    warn("rig", text +
                    " (--skip-excitation-check: running it anyway; the supervisor still "
                    "clamps and trips)");
    return;
  }
  throw UsageError("rig excite: " + text +
                   ". Nothing was sent to the rig; --skip-excitation-check runs it anyway");
}

void run(const RigArgs& a, bool excite) {
  if (a.out.empty()) throw UsageError("rig: --out LOG is required");
  // The log and its sidecar must not be any file the run reads (with --force the writer would
  // replace the controller or parameters it was started with).
  {
    namespace fs = std::filesystem;
    const std::string sidecar = datasets::sidecar_path(a.out);
    std::vector<std::pair<std::string, std::string>> inputs = {
        {"--controller", a.controller}, {"--params", a.params_file}, {"--rls-model", a.rls_model}};
    const rig::BackendSpec spec = rig::parse_backend_spec(a.backend);
    if (spec.kind == rig::BackendSpec::Kind::kReplay) inputs.emplace_back("replay log", spec.path);
    for (const auto& [what, in] : inputs) {
      if (in.empty() || !fs::exists(in)) continue;
      for (const std::string& written : {a.out, sidecar}) {
        std::error_code ec;
        if (fs::exists(written) && fs::equivalent(written, in, ec)) {
          throw UsageError("rig: --out " + a.out + " would write " + written + ", which is the " +
                           what + " file this run reads; choose another --out");
        }
      }
    }
  }
  if (!a.mcap.empty() && (a.mcap == a.out || a.mcap == datasets::sidecar_path(a.out))) {
    throw UsageError("rig: --mcap " + a.mcap + " is the log or its sidecar; choose another file");
  }
  // The live view's server is made before anything runs: a wrong --serve (or a public address
  // without --serve-public, which the server refuses) is a usage error.
  std::unique_ptr<live::Server> server;
  live::ServerOptions so;
  if (!a.serve.empty()) {
    try {
      so = live::parse_serve_address(a.serve, "--serve");
      so.allow_public = a.serve_public;
      server = std::make_unique<live::Server>(so);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("rig: ") + e.what());
    }
  }
  const model::PhysicalParams p =
      a.params_file.empty() ? model::preset(a.preset) : datasets::load_params(a.params_file);
  std::unique_ptr<rig::Backend> backend = make_backend(a, p);
  const double ts = backend->period_s();
  std::optional<datasets::Excitation> excitation;
  if (excite) {
    excitation = datasets::Excitation::parse(a.input);
    preflight_excitation(a, *excitation, p, ts);
  }
  std::unique_ptr<control::Controller> controller =
      excite ? rig::make_excitation_controller(*excitation, ts)
             : rig::load_controller(a.controller, ts);

  rig::LoopOptions o;
  o.duration_s = a.duration_s;
  o.limits = a.limits;
  o.realtime = !a.no_realtime;
  o.calibration_samples = backend->describe().rfind("replay:", 0) == 0 ? 0 : a.calibration_samples;
  o.log_path = a.out;
  o.overwrite = a.force;
  o.live_rls = a.live_rls;
  o.rls_model_path = a.rls_model;
  o.metadata.has_params = true;
  o.metadata.params = p;
  o.metadata.preset = a.params_file.empty() ? a.preset : "";
  o.metadata.elements = 1;
  if (excite) {
    o.metadata.input = a.input;
  } else {
    o.metadata.extra["rig_controller_file"] = a.controller;
    o.metadata.extra["rig_controller_sha256"] = datasets::file_sha256(a.controller);
  }
  o.print = [](const std::string& line) { progress() << "flexid rig: " << line << "\n"; };
  o.stop_request = &stop_flag();
  o.platform_check_s = a.platform_check_s;
  // The live view and the MCAP recording: observers on the loop's writer thread (docs/live.md).
  std::unique_ptr<live::McapSink> mcap;
  std::vector<std::unique_ptr<live::RigTopics>> topics;
  if (server) {
    if (!live::is_loopback_address(so.address)) {
      progress() << "flexid rig: warning: the live view listens on " << so.address
                 << ", reachable from the network (--serve-public); it is read-only and "
                    "unauthenticated: anyone who can reach it sees the run\n";
    }
    progress() << "flexid rig: live view: " << server->url()
               << " (Foxglove Studio: " << server->websocket_url() << ")\n";
    topics.push_back(std::make_unique<live::RigTopics>(*server));
    o.observers.push_back(topics.back().get());
  }
  if (!a.mcap.empty()) {
    std::map<std::string, std::string> run_meta = {{"log", a.out}, {"backend", a.backend}};
    run_meta[excite ? "input" : "controller_file"] = excite ? a.input : a.controller;
    datasets::McapOptions mcap_options;
    mcap_options.compression = datasets::parse_mcap_compression(a.mcap_compression);
    mcap = std::make_unique<live::McapSink>(a.mcap, a.force, std::move(run_meta), mcap_options);
    topics.push_back(std::make_unique<live::RigTopics>(
        *mcap, live::RigTopicsOptions{.max_signal_rate_hz = 0.0}));
    o.observers.push_back(topics.back().get());
  }
  rig::RunReport r;
  {
    const StopOnSignal stop;
    r = rig::run_loop(*backend, *controller, o);
  }
  record_written(a.out);
  record_written(datasets::sidecar_path(a.out));
  results() << "log: " << a.out << "\n" << r.summary() << "\n";
  nlohmann::json live_json = nlohmann::json::object();
  if (mcap) {
    mcap->finish();
    record_written(a.mcap);
    results() << "mcap: " << a.mcap << " (" << mcap->messages() << " messages)\n";
    live_json["mcap"] = {{"file", a.mcap}, {"messages", mcap->messages()}};
  }
  if (server) {
    const live::ServerCounters c = server->counters();
    results() << "live view: " << c.connections << " client(s), " << c.messages_sent
              << " messages sent, " << c.messages_dropped << " dropped (slow clients), "
              << c.requests_refused << " requests refused (read-only)\n";
    live_json["serve"] = {{"url", server->url()},
                          {"clients", c.connections},
                          {"messages_sent", c.messages_sent},
                          {"messages_dropped", c.messages_dropped},
                          {"requests_refused", c.requests_refused},
                          {"connections_refused", c.connections_refused}};
  }
  const std::string rls_path = a.rls_model.empty() ? a.out + ".rls-model.yaml" : a.rls_model;
  if (r.rls_model) {
    record_written(rls_path);
    results() << "live RLS: modes " << ident::describe_modes(*r.rls_modes) << "; model saved to "
              << rls_path << "\n";
  }
  nlohmann::json& j = summary();
  j["log"] = a.out;
  j["backend"] = a.backend;
  j["clean"] = r.clean;
  j["stop_reason"] = r.stop_reason;
  j["interrupted"] = stop_requested();
  j["ticks"] = r.timing.ticks;
  j["deadline_misses"] = r.timing.deadline_misses;
  j["latency_us"] = {{"p50", to_json(r.timing.p50_us)},
                     {"p99", to_json(r.timing.p99_us)},
                     {"p999", to_json(r.timing.p999_us)},
                     {"max", to_json(r.timing.max_us)}};
  j["rows_logged"] = r.rows_logged;
  j["sensor_packets"] = {{"accepted", r.counters.sensor.accepted},
                         {"lost", r.counters.sensor.lost},
                         {"dropped", r.counters.sensor.dropped()}};
  j["realtime"] = r.realtime.summary();
  if (!live_json.empty()) j["live"] = live_json;
  if (r.rls_model) {
    j["live_rls"] = {{"modes", ident::describe_modes(*r.rls_modes)}, {"model", rls_path}};
  }
  if (!r.clean) {
    throw CommandExit(kExitDeviceFault, "rig: stopped: " + r.stop_reason);
  }
  if (stop_requested()) {
    throw CommandExit(kExitInterrupted,
                      "rig: interrupted; torque ramped to zero, log kept: " + a.out);
  }
}

void add_common(CLI::App* cmd, RigArgs& a) {
  cmd->add_option("--backend", a.backend,
                  "sim (the simulated rig paced at its period), sim:fast (the same, unpaced), "
                  "udp://HOST:PORT or replay:LOG")
      ->capture_default_str();
  cmd->add_option("--duration", a.duration_s, "Run length [s]")
      ->capture_default_str()
      ->check(finite_in(0.0, 86400.0, "s", true));
  cmd->add_flag("--live-rls", a.live_rls,
                "Run the grey-box RLS (seed eq. 4.50) on the live samples; estimates logged as "
                "ctrl_rls_* columns, last model saved");
  cmd->add_option("--rls-model", a.rls_model,
                  "Where to save the last RLS model (default LOG.rls-model.yaml)");
  cmd->add_option("--out", a.out, "Log to write (CSV + YAML sidecar)")->required();
  cmd->add_flag("--force", a.force, "Overwrite an existing log (and MCAP file)");
  cmd->add_option("--serve", a.serve,
                  "Serve a live view of the run on HOST:PORT (127.0.0.1:8765; port 0: any free "
                  "one): a web page, and the Foxglove WebSocket protocol for Foxglove Studio");
  cmd->add_flag("--serve-public", a.serve_public,
                "Allow --serve on an address other than loopback (reachable from the network)");
  cmd->add_option("--mcap", a.mcap,
                  "Also record the live topics (every sample, status, live RLS) as MCAP");
  cmd->add_option("--mcap-compression", a.mcap_compression,
                  "MCAP chunk compression: zstd (as ROS 2 and the mcap CLI write) or none")
      ->check(CLI::IsMember({"zstd", "none"}))
      ->capture_default_str();
  cmd->add_option("--preset", a.preset, "Rig parameters for sim (ist, ist-rig)")
      ->capture_default_str();
  cmd->add_option("--params", a.params_file, "Rig parameters YAML instead of a preset");
  cmd->add_option("--period", a.period_s, "Loop period [s] (sim; udp: the target's)")
      ->capture_default_str()
      ->check(finite_in(1e-5, 1.0, "s"));
  add_safety_limit_options(cmd, a.limits);
  // At least one: with none the encoder zero and gauge offsets are not taken, and the arm
  // starts wherever it rests (0.97 rad in a test) while the controller assumes 0.
  cmd->add_option("--calibration-samples", a.calibration_samples,
                  "Samples averaged for encoder zero and gauge offsets")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--gauge-noise", a.gauge_noise, "sim: gauge noise std [1/m]")
      ->capture_default_str()
      ->check(finite_in(0.0, 10.0, "1/m"));
  cmd->add_flag("--no-realtime", a.no_realtime, "Do not request SCHED_FIFO / mlockall");
  add_integrator_option(cmd, a.integrator);
  add_log_options(cmd, a.replay_log);
  add_link_options(cmd, a.link);
  cmd->add_option(
         "--platform-check", a.platform_check_s,
         "Paced backends: seconds of wake-up latency measurement before the run (0: skip); "
         "the verdict goes to the log")
      ->capture_default_str()
      ->check(finite_in(0.0, 60.0, "s"));
}

struct KeygenArgs {
  std::string out;
};

void keygen(const KeygenArgs& a) {
  const rig::protocol::Key k = rig::write_new_key_file(a.out);
  const std::string id = rig::protocol::key_id(rig::protocol::MacKey(k));
  record_written(a.out);
  summary()["key_file"] = a.out;
  summary()["key_id"] = id;
  results() << "rig key written to " << a.out << " (mode 0600), key id " << id
            << ": give the target the same file (`flexid rig-emulator --key " << a.out << "`)\n";
}

struct CheckArgs {
  double period_s = 1e-3;
  double duration_s = 5.0;
  int sensor_timeout_periods = rig::SafetyLimits{}.sensor_timeout_periods;
  bool no_realtime = false;
};

void check(const CheckArgs& a) {
  progress() << "flexid rig check: measuring wake-up latency for " << a.duration_s << " s at "
             << a.period_s * 1e3 << " ms...\n";
  const rig::RealtimeStatus rt =
      a.no_realtime ? rig::RealtimeStatus{} : rig::setup_realtime_thread({});
  if (!rt.warning.empty()) warn("rig check", rt.warning);
  const rig::WakeupLatency w = rig::measure_wakeup_latency(a.period_s, a.duration_s);
  const rig::PlatformVerdict v = rig::assess_platform(w, rt, a.sensor_timeout_periods);
  // Stable key: value lines (docs/rig-protocol.md, "Knowing the platform").
  summary() = {{"period_s", a.period_s},
               {"samples", w.samples},
               {"scheduling", rt.summary()},
               {"rt_kernel", v.rt_kernel},
               {"isolated_cpus", v.isolated_cpus},
               {"wakeup_p50_us", to_json(w.p50_us)},
               {"wakeup_p99_us", to_json(w.p99_us)},
               {"wakeup_p999_us", to_json(w.p999_us)},
               {"wakeup_max_us", to_json(w.max_us)},
               {"later_than_period", w.over_period},
               {"holds_period", v.holds_period},
               {"sensor_timeout_periods", a.sensor_timeout_periods},
               {"holds_sensor_timeout", v.holds_sensor_timeout},
               {"suggested_sensor_timeout_periods", v.suggested_sensor_timeout_periods}};
  results() << "period_s: " << a.period_s << "\n"
            << "samples: " << w.samples << "\n"
            << "scheduling: " << rt.summary() << "\n"
            << "rt_kernel: " << (v.rt_kernel ? "yes" : "no") << "\n"
            << "isolated_cpus: \"" << v.isolated_cpus << "\"\n"
            << "wakeup_p50_us: " << w.p50_us << "\n"
            << "wakeup_p99_us: " << w.p99_us << "\n"
            << "wakeup_p999_us: " << w.p999_us << "\n"
            << "wakeup_max_us: " << w.max_us << "\n"
            << "later_than_period: " << w.over_period << "\n"
            << "holds_period: " << (v.holds_period ? "yes" : "no") << "\n"
            << "sensor_timeout_periods: " << a.sensor_timeout_periods << "\n"
            << "holds_sensor_timeout: " << (v.holds_sensor_timeout ? "yes" : "no") << "\n"
            << "suggested_sensor_timeout_periods: " << v.suggested_sensor_timeout_periods << "\n";
  progress() << "flexid rig check: " << v.summary << "\n";
  if (!v.advice.empty()) throw CommandExit(kExitDeviceFault, "rig check: " + v.advice);
}

const bool registered = register_command("rig", [](CLI::App& app) {
  auto* rig_cmd =
      app.add_subcommand("rig", "Run controllers and experiments on a rig (sim, udp, replay)");
  rig_cmd->require_subcommand(1);
  auto run_args = std::make_shared<RigArgs>();
  auto* run_cmd = rig_cmd->add_subcommand("run", "Run a controller file on a backend");
  add_common(run_cmd, *run_args);
  run_cmd->add_option("--controller", run_args->controller, "Controller YAML")->required();
  run_cmd->callback([run_args] { run(*run_args, false); });
  auto ex_args = std::make_shared<RigArgs>();
  auto* ex_cmd = rig_cmd->add_subcommand(
      "excite", "Identification experiment: step, prbs, multisine, ... or joint-square (PD)");
  add_common(ex_cmd, *ex_args);
  ex_cmd
      ->add_option("--input", ex_args->input, "Excitation spec, e.g. prbs:amplitude=0.05,hold=0.01")
      ->required();
  ex_cmd->add_flag("--skip-excitation-check", ex_args->skip_excitation_check,
                   "Run even when the excitation is predicted to break the torque or tip limit");
  ex_cmd->callback([ex_args] { run(*ex_args, true); });

  auto kg_args = std::make_shared<KeygenArgs>();
  auto* kg_cmd = rig_cmd->add_subcommand(
      "keygen", "Make a rig key file (protocol v2 pre-shared key, mode 0600) for host and target");
  kg_cmd->add_option("--out", kg_args->out, "Key file to create (never replaces a file)")
      ->required();
  kg_cmd->callback([kg_args] { keygen(*kg_args); });

  auto ck_args = std::make_shared<CheckArgs>();
  auto* ck_cmd = rig_cmd->add_subcommand(
      "check",
      "Measure this host's wake-up latency (like cyclictest) and say whether it can hold "
      "the period and the sensor timeout; exit 4 when it cannot");
  ck_cmd->add_option("--period", ck_args->period_s, "Loop period [s]")
      ->capture_default_str()
      ->check(finite_in(1e-5, 1.0, "s"));
  ck_cmd->add_option("--duration", ck_args->duration_s, "Measurement length [s]")
      ->capture_default_str()
      ->check(finite_in(0.01, 3600.0, "s"));
  ck_cmd
      ->add_option("--sensor-timeout", ck_args->sensor_timeout_periods,
                   "The rig run's sensor timeout [periods]")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  ck_cmd->add_flag("--no-realtime", ck_args->no_realtime, "Measure without SCHED_FIFO / mlockall");
  ck_cmd->callback([ck_args] { check(*ck_args); });
});

}  // namespace
}  // namespace flexid::cli
