// libFuzzer target for the excitation spec parser (datasets/excitation.hpp): the text of
// `--input` and of open-loop controller files, which decides what the rig is commanded.
// Bad input must end in std::invalid_argument (or std::runtime_error for an unreadable csv:
// table). What parses must be finite wherever it is sampled, stay within its reported peak, and
// its canonical spec must parse to the same canonical spec (and the same signal).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <string>

#include "flexid/datasets/excitation.hpp"

namespace fd = flexid::datasets;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 512) return 0;
  const std::string spec(reinterpret_cast<const char*>(data), size);
  // Tables name files: the fuzzer must not read the machine's files.
  if (spec.find("csv") != std::string::npos) return 0;
  fd::Excitation e;
  try {
    e = fd::Excitation::parse(spec);
  } catch (const std::invalid_argument&) {
    return 0;
  } catch (const std::exception& x) {
    std::abort();  // anything else is a parser bug
  }
  const fd::Excitation again = fd::Excitation::parse(e.spec());
  if (again.spec() != e.spec()) std::abort();
  if (!std::isfinite(e.peak())) std::abort();
  for (double t : {0.0, 1e-3, 0.0123, 0.5, 1.0, 7.77, 100.0}) {
    const double v = e.value(t);
    if (!std::isfinite(v)) std::abort();
    if (std::abs(v) > e.peak() * (1.0 + 1e-9) + 1e-12 && e.kind() != "multisine") std::abort();
    // Multisine peaks come from a 64-point-per-period grid: within 0.2 %.
    if (std::abs(v) > e.peak() * 1.003 + 1e-12) std::abort();
    if (again.value(t) != v) std::abort();
  }
  return 0;
}
