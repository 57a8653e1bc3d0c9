// The hand-written JSON text against nlohmann's parser: every string reads back as written, and
// nothing that could end an HTML <script> block is left in the text.
#include "flexid/datasets/json_text.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

namespace flexid::datasets {
namespace {

TEST(JsonText, EveryByteStringReadsBackAndNoScriptEndSurvives) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> byte(1, 127);  // ASCII: the parser checks UTF-8 otherwise
  for (int trial = 0; trial < 2000; ++trial) {
    std::string s;
    const int n = trial % 40;
    for (int i = 0; i < n; ++i) s += static_cast<char>(byte(rng));
    if (trial % 7 == 0) s += "</script><!--&";
    std::string text;
    append_json_string(text, s);
    EXPECT_EQ(text.find('<'), std::string::npos);
    EXPECT_EQ(text.find('>'), std::string::npos);
    EXPECT_EQ(nlohmann::json::parse(text).get<std::string>(), s);
  }
}

TEST(JsonText, NumbersKeepNineDigitsAndNonFiniteBecomesNull) {
  std::string text = "[";
  for (const double v : {3.14159265358979, -2.5e-7, 1e300, 0.0}) {
    append_json_number(text, v);
    text += ',';
  }
  append_json_number(text, std::nan(""));
  text += ',';
  append_json_number(text, -INFINITY);
  text += ']';
  const auto j = nlohmann::json::parse(text);
  EXPECT_NEAR(j[0].get<double>(), 3.14159265358979, 5e-9);
  EXPECT_DOUBLE_EQ(j[1].get<double>(), -2.5e-7);
  EXPECT_DOUBLE_EQ(j[2].get<double>(), 1e300);
  EXPECT_TRUE(j[4].is_null());
  EXPECT_TRUE(j[5].is_null());
  EXPECT_EQ(text.substr(1, 10), "3.14159265");
}

}  // namespace
}  // namespace flexid::datasets
