#pragma once
// The message of the exception f throws ("(no error)" when it throws none): for tests of what
// an error says.
#include <exception>
#include <functional>
#include <string>

namespace flexid::test {

inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace flexid::test
