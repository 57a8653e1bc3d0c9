#pragma once
// Names value-parameterized tests after their string parameter ("pf-imc" -> "pf_imc"): gtest
// allows only alphanumerics and underscores in test names.
#include <gtest/gtest.h>

#include <string>

namespace flexid::test {

struct DashesToUnderscores {
  std::string operator()(const ::testing::TestParamInfo<std::string>& info) const {
    std::string n = info.param;
    for (char& c : n) c = c == '-' ? '_' : c;
    return n;
  }
};

}  // namespace flexid::test
