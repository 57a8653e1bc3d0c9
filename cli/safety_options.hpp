#pragma once
// The rig loop's safety-limit options, shared by `rig run|excite` and `scenarios run --backend`
// (defaults are rig::SafetyLimits').
#include <CLI/CLI.hpp>

#include "flexid/rig/safety.hpp"

namespace flexid::cli {

/// Adds --torque-limit, --rate-limit, --joint-min, --joint-max, --tip-limit, --sensor-timeout
/// bound to l; `note` prefixes each description (e.g. "With --backend: ").
void add_safety_limit_options(CLI::App* cmd, rig::SafetyLimits& l, const std::string& note = "");

}  // namespace flexid::cli
