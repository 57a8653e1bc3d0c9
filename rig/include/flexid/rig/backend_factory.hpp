#pragma once
// The one place a --backend spec becomes a backend (`flexid rig run|excite`, the scenario
// studies): sim and sim:fast (the simulated rig), udp://HOST:PORT (a target), replay:LOG.
#include <memory>

#include "flexid/datasets/log_import.hpp"
#include "flexid/rig/backend.hpp"
#include "flexid/rig/emulated_rig.hpp"
#include "flexid/rig/udp_backend.hpp"

namespace flexid::rig {

struct BackendOptions {
  /// The loop period [s]: the simulated rig's step, the target's period.
  double period_s = 1e-3;
  /// sim, sim:fast: the simulated rig (parameters, simulator, sensor noise); its period is
  /// period_s.
  EmulatedRigOptions sim;
  /// udp: the link (key or insecure, bind address, timeouts); host and port come from the
  /// spec, the period from period_s.
  UdpBackendOptions udp;
  /// replay: how to read the log (a flexid log, or another tool's columns mapped).
  datasets::LogImportOptions replay_import;
};

/// Throws std::invalid_argument for options the backend rejects (e.g. a udp link without a key
/// and without insecure), naming them.
std::unique_ptr<Backend> make_backend(const BackendSpec& spec, const BackendOptions& options);

}  // namespace flexid::rig
