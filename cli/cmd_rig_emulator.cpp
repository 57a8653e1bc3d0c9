// flexid rig-emulator: the simulated rig served over docs/rig-protocol.md at its period in real
// time, with its own watchdog and fault injection, as a separate process.
#include <csignal>
#include <iostream>

#include "command.hpp"
#include "flexid/datasets/params_io.hpp"
#include "flexid/rig/emulator.hpp"
#include "flexid/rig/realtime.hpp"

namespace flexid::cli {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_stop(int) { g_stop.store(true); }

struct EmulatorArgs {
  std::string preset = "ist-rig";
  std::string params_file;
  std::string listen = "127.0.0.1:5005";
  double period_s = 1e-3;
  double watchdog_ms = 20.0;
  double duration_s = 0.0;
  double loss = 0.0, duplicate = 0.0, delay_ms = 0.0, jitter_ms = 0.0;
  double stall_at_s = -1.0, stall_ms = 0.0;
  double gauge_noise = 0.0;
  bool no_realtime = false;
};

void run(const EmulatorArgs& a) {
  rig::EmulatorOptions o;
  o.rig.params = a.params_file.empty() ? model::preset(a.preset) : datasets::load_params(a.params_file);
  o.rig.simulator.sample_period_s = a.period_s;
  o.rig.watchdog_s = a.watchdog_ms * 1e-3;
  o.rig.gauge_noise_std = a.gauge_noise;
  const auto colon = a.listen.rfind(':');
  if (colon == std::string::npos) throw UsageError("--listen expects HOST:PORT, got '" + a.listen + "'");
  o.listen_host = a.listen.substr(0, colon);
  try {
    o.listen_port = std::stoi(a.listen.substr(colon + 1));
  } catch (const std::exception&) {
    throw UsageError("--listen: bad port in '" + a.listen + "'");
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
    if (!rt.warning.empty()) std::cerr << "flexid rig-emulator: warning: " << rt.warning << "\n";
  }
  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  std::cout << "flexid rig-emulator: serving " << (a.params_file.empty() ? a.preset : a.params_file)
            << " on " << o.listen_host << ":" << emulator.port() << " every " << a.period_s * 1e3
            << " ms, watchdog " << a.watchdog_ms << " ms" << std::endl;
  emulator.run(g_stop);
  const rig::EmulatorStats s = emulator.stats();
  std::cout << "flexid rig-emulator: " << s.ticks << " ticks, " << s.sensor_sent << " sensor packets sent, "
            << s.commands.accepted << " commands accepted (" << s.commands.dropped() << " dropped, "
            << s.commands.lost << " lost), " << s.late_commands << " late, " << s.watchdog_trips
            << " watchdog trips, " << s.overruns << " overruns" << std::endl;
  if (s.simulation_fault) {
    std::cout << "flexid rig-emulator: " << s.fault_message.data()
              << " (latched: the rig reported a fault to every session after it)" << std::endl;
  }
}

const bool registered = register_command("rig-emulator", [](CLI::App& app) {
  auto a = std::make_shared<EmulatorArgs>();
  auto* cmd = app.add_subcommand("rig-emulator", "Serve the simulated rig over the UDP rig protocol");
  cmd->add_option("--preset", a->preset, "Rig parameters (ist, ist-rig)")->capture_default_str();
  cmd->add_option("--params", a->params_file, "Rig parameters YAML instead of a preset");
  cmd->add_option("--listen", a->listen, "HOST:PORT to serve on (port 0: any)")->capture_default_str();
  cmd->add_option("--period", a->period_s, "Sample period [s]")->capture_default_str();
  cmd->add_option("--watchdog-ms", a->watchdog_ms, "Torque off after this long without a command")
      ->capture_default_str();
  cmd->add_option("--duration", a->duration_s, "Stop after this device time [s] (0: until SIGINT)");
  cmd->add_option("--loss", a->loss, "Sensor packet loss probability");
  cmd->add_option("--duplicate", a->duplicate, "Sensor packet duplication probability");
  cmd->add_option("--delay-ms", a->delay_ms, "Constant extra delay of sensor packets");
  cmd->add_option("--jitter-ms", a->jitter_ms, "Uniform extra delay in [0, jitter]");
  cmd->add_option("--stall-at", a->stall_at_s, "Hang at this device time [s]");
  cmd->add_option("--stall-ms", a->stall_ms, "... for this long");
  cmd->add_option("--gauge-noise", a->gauge_noise, "Gauge noise std [1/m]");
  cmd->add_flag("--no-realtime", a->no_realtime, "Do not request SCHED_FIFO / mlockall");
  cmd->callback([a] { run(*a); });
});

}  // namespace
}  // namespace flexid::cli
