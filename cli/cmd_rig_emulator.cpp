// flexid rig-emulator: the simulated rig served over docs/rig-protocol.md at its period in real
// time, with its own watchdog and fault injection, as a separate process.
#include <iostream>

#include "command.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/rig/emulator.hpp"
#include "flexid/rig/key_file.hpp"
#include "flexid/rig/realtime.hpp"
#include "interrupt.hpp"
#include "option_checks.hpp"
#include "output.hpp"

namespace flexid::cli {
namespace {

struct EmulatorArgs {
  std::string preset{model::kDefaultPreset};
  std::string params_file;
  std::string listen = "127.0.0.1:5005";
  double period_s = 1e-3;
  double watchdog_ms = 20.0;
  double duration_s = 0.0;
  double loss = 0.0, duplicate = 0.0, delay_ms = 0.0, jitter_ms = 0.0;
  double stall_at_s = -1.0, stall_ms = 0.0;
  double gauge_noise = 0.0;
  bool no_realtime = false;
  std::string key_file;
  bool insecure = false;
  bool listen_public = false;
  bool no_watchdog = false;
  std::string integrator;
};

void run(const EmulatorArgs& a) {
  rig::EmulatorOptions o;
  o.rig.params =
      a.params_file.empty() ? model::preset(a.preset) : datasets::load_params(a.params_file);
  o.rig.simulator.sample_period_s = a.period_s;
  o.rig.simulator.method =
      a.integrator.empty() ? model::kDefaultIntegrator : model::parse_integrator(a.integrator);
  o.rig.watchdog_s = a.no_watchdog ? 0.0 : a.watchdog_ms * 1e-3;
  o.no_watchdog = a.no_watchdog;
  o.rig.gauge_noise_std = a.gauge_noise;
  try {
    const rig::HostPort h = rig::parse_host_port(a.listen, "--listen", true);
    o.listen_host = h.host;
    o.listen_port = h.port;
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  o.listen_public = a.listen_public;
  if (a.insecure && !a.key_file.empty())
    throw UsageError("rig-emulator: --key and --insecure exclude each other");
  if (a.insecure) {
    o.insecure = true;
    std::cerr << "flexid rig-emulator: warning: --insecure: protocol v1, the first host that "
                 "sends a command drives the arm, nothing is authenticated\n";
  } else if (a.key_file.empty()) {
    throw UsageError(
        "rig-emulator: protocol v2 needs the rig key: --key FILE (`flexid rig keygen "
        "--out FILE`; the host uses the same file), or --insecure for v1");
  } else {
    o.key = rig::load_key_file(a.key_file);
  }
  if (a.no_watchdog) {
    std::cerr << "flexid rig-emulator: warning: --no-watchdog: torque stays on when the host "
                 "stops sending commands (until the peer timeout)\n";
  }
  if (a.listen_public) {
    std::cerr << "flexid rig-emulator: warning: --listen-public: serving the arm on " << a.listen
              << (o.insecure ? " WITHOUT authentication" : "") << "\n";
  }
  o.duration_s = a.duration_s;
  o.faults.loss_probability = a.loss;
  o.faults.duplicate_probability = a.duplicate;
  o.faults.delay_s = a.delay_ms * 1e-3;
  o.faults.jitter_s = a.jitter_ms * 1e-3;
  o.faults.stall_at_s = a.stall_at_s;
  o.faults.stall_duration_s = a.stall_ms * 1e-3;
  rig::Emulator emulator(o);
  if (!a.no_realtime) {
    const auto rt = rig::setup_realtime_thread({});
    if (!rt.warning.empty()) warn("rig-emulator", rt.warning);
  }
  const StopOnSignal stop;
  results() << "flexid rig-emulator: serving " << (a.params_file.empty() ? a.preset : a.params_file)
            << " on " << o.listen_host << ":" << emulator.port() << " every " << a.period_s * 1e3
            << " ms, watchdog "
            << (a.no_watchdog ? std::string("off") : std::to_string(a.watchdog_ms) + " ms")
            << ", protocol " << (o.insecure ? "v1 (insecure)" : "v2, key id " + emulator.key_id())
            << std::endl;
  emulator.run(stop_flag());
  const rig::EmulatorStats s = emulator.stats();
  summary() = {{"ticks", s.ticks},
               {"sensor_sent", s.sensor_sent},
               {"commands_accepted", s.commands.accepted},
               {"commands_dropped", s.commands.dropped()},
               {"commands_lost", s.commands.lost},
               {"late_commands", s.late_commands},
               {"watchdog_trips", s.watchdog_trips},
               {"overruns", s.overruns},
               {"dropped_unauthenticated", s.commands.unauthenticated},
               {"dropped_wrong_version", s.commands.wrong_version},
               {"dropped_foreign_peer", s.commands.foreign_peer},
               {"dropped_no_session", s.commands.no_session},
               {"dropped_short", s.commands.short_packets},
               {"sessions_refused", s.sessions_refused},
               {"simulation_fault", s.simulation_fault}};
  results() << "flexid rig-emulator: " << s.ticks << " ticks, " << s.sensor_sent
            << " sensor packets sent, " << s.commands.accepted << " commands accepted ("
            << s.commands.dropped() << " dropped, " << s.commands.lost << " lost), "
            << s.late_commands << " late, " << s.watchdog_trips << " watchdog trips, " << s.overruns
            << " overruns; dropped: " << s.commands.unauthenticated << " unauthenticated, "
            << s.commands.wrong_version << " wrong version, " << s.commands.foreign_peer
            << " foreign peer, " << s.commands.no_session << " without a session, "
            << s.commands.short_packets << " short, " << s.sessions_refused << " sessions refused"
            << std::endl;
  if (s.simulation_fault) {
    summary()["fault_message"] = std::string(s.fault_message.data());
    results() << "flexid rig-emulator: " << s.fault_message.data()
              << " (latched: the rig reported a fault to every session after it)" << std::endl;
  }
}

const bool registered = register_command("rig-emulator", [](CLI::App& app) {
  auto a = std::make_shared<EmulatorArgs>();
  auto* cmd =
      app.add_subcommand("rig-emulator", "Serve the simulated rig over the UDP rig protocol");
  cmd->add_option("--preset", a->preset, "Rig parameters (ist, ist-rig)")->capture_default_str();
  cmd->add_option("--params", a->params_file, "Rig parameters YAML instead of a preset");
  cmd->add_option("--listen", a->listen, "HOST:PORT to serve on (port 0: any)")
      ->capture_default_str();
  cmd->add_option("--period", a->period_s, "Sample period [s]")
      ->capture_default_str()
      ->check(finite_in(1e-5, 1.0, "s"));
  cmd->add_option("--watchdog-ms", a->watchdog_ms, "Torque off after this long without a command")
      ->capture_default_str()
      ->check(finite_in(0.0, 10000.0, "ms", true));
  cmd->add_flag("--no-watchdog", a->no_watchdog, "No target watchdog (warning; tests only)");
  add_integrator_option(cmd, a->integrator);
  cmd->add_option("--key", a->key_file, "Rig key file (protocol v2; the host uses the same)");
  cmd->add_flag("--insecure", a->insecure, "Protocol v1: no authentication (warning)");
  cmd->add_flag("--listen-public", a->listen_public,
                "Allow a --listen address that is not loopback (serves the arm to the network)");
  cmd->add_option("--duration", a->duration_s, "Stop after this device time [s] (0: until SIGINT)")
      ->check(finite_in(0.0, 1e6, "s"));
  cmd->add_option("--loss", a->loss, "Sensor packet loss probability")
      ->check(finite_in(0.0, 1.0, ""));
  cmd->add_option("--duplicate", a->duplicate, "Sensor packet duplication probability")
      ->check(finite_in(0.0, 1.0, ""));
  cmd->add_option("--delay-ms", a->delay_ms, "Constant extra delay of sensor packets")
      ->check(finite_in(0.0, 200.0, "ms"));
  cmd->add_option("--jitter-ms", a->jitter_ms, "Uniform extra delay in [0, jitter]")
      ->check(finite_in(0.0, 200.0, "ms"));
  cmd->add_option("--stall-at", a->stall_at_s, "Hang at this device time [s]")
      ->check(finite_in(-1.0, 1e6, "s"));
  cmd->add_option("--stall-ms", a->stall_ms, "... for this long")
      ->check(finite_in(0.0, 3.6e6, "ms"));
  cmd->add_option("--gauge-noise", a->gauge_noise, "Gauge noise std [1/m]")
      ->check(finite_in(0.0, 10.0, "1/m"));
  cmd->add_flag("--no-realtime", a->no_realtime, "Do not request SCHED_FIFO / mlockall");
  cmd->callback([a] { run(*a); });
});

}  // namespace
}  // namespace flexid::cli
