// The one backend factory.
#include "flexid/rig/backend_factory.hpp"

#include "flexid/rig/replay_backend.hpp"
#include "flexid/rig/sim_backend.hpp"

namespace flexid::rig {

std::unique_ptr<Backend> make_backend(const BackendSpec& spec, const BackendOptions& o) {
  switch (spec.kind) {
    case BackendSpec::Kind::kSim: {
      SimBackendOptions so;
      so.realtime = spec.realtime;
      so.rig = o.sim;
      so.rig.simulator.sample_period_s = o.period_s;
      return std::make_unique<SimBackend>(so);
    }
    case BackendSpec::Kind::kUdp: {
      UdpBackendOptions u = o.udp;
      u.host = spec.host;
      u.port = spec.port;
      u.period_s = o.period_s;
      return std::make_unique<UdpBackend>(u);
    }
    case BackendSpec::Kind::kReplay:
      return std::make_unique<ReplayBackend>(
          ReplayBackendOptions{spec.path, false, o.replay_import});
  }
  throw std::logic_error("make_backend: unknown backend kind");
}

}  // namespace flexid::rig
