#include "flexid/datasets/yaml_io.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "flexid_test/error_of.hpp"
#include "flexid_test/matrix_compare.hpp"
#include "flexid_test/temp_dir.hpp"

namespace flexid::datasets {
namespace {

using flexid::test::matrices_near;
using flexid::test::TempDir;

using flexid::test::error_of;

TEST(YamlDocument, RoundTripsScalarsSequencesMatricesAndNestedMapsExactly) {
  TempDir dir;
  Eigen::MatrixXd m(2, 3);
  m << 1.0 / 3.0, -2.5e-300, 7.0, 0.1, 1e300, -0.0;
  YamlWriter w;
  w.write("ratio", 1.0 / 7.0);
  w.write("count", 42);
  w.write("label", std::string("joint-pd: kp=600, kv=8"));
  w.write("values", std::vector<double>{0.045, 0.18, 0.32});
  w.write("names", std::vector<std::string>{"theta", "eta1"});
  w.write("M", m);
  w.begin_map("outer");
  w.write("x", 2.0);
  w.begin_map("inner");
  w.write("y", -1e-12);
  w.end_map();
  w.end_map();
  w.save(dir.file("doc.yaml"));

  const YamlReader r = YamlReader::open(dir.file("doc.yaml"));
  EXPECT_EQ(r.number("ratio"), 1.0 / 7.0);  // exact: 17 significant digits are written
  EXPECT_EQ(r.integer("count"), 42);
  EXPECT_EQ(r.text("label"), "joint-pd: kp=600, kv=8");
  EXPECT_EQ(r.numbers("values"), (std::vector<double>{0.045, 0.18, 0.32}));
  EXPECT_EQ(r.texts("names"), (std::vector<std::string>{"theta", "eta1"}));
  EXPECT_TRUE(matrices_near(r.matrix("M"), m, 0.0));
  EXPECT_EQ(r.child("outer").number("x"), 2.0);
  EXPECT_EQ(r.child("outer").child("inner").number("y"), -1e-12);
  EXPECT_EQ(r.keys(),
            (std::vector<std::string>{"ratio", "count", "label", "values", "names", "M", "outer"}));
}

TEST(YamlDocument, StartsWithTheStandardDirectiveNotOpenCvsAndWritesMatricesAsPlainRows) {
  YamlWriter w;
  w.write("a", 1.5);
  w.write("M", Eigen::MatrixXd::Identity(2, 2));
  const std::string s = w.str();
  EXPECT_EQ(s.rfind("%YAML 1.1\n---\n", 0), 0u) << s;  // PyYAML rejects "%YAML:1.0"
  EXPECT_EQ(s.find("opencv-matrix"), std::string::npos) << s;
  EXPECT_NE(s.find("a: 1.5"), std::string::npos) << s;
}

TEST(YamlDocument, InfinityRoundTripsInYamlAndJsonButNanIsRefused) {
  const double inf = std::numeric_limits<double>::infinity();
  YamlWriter w;
  w.write("sigma", std::vector<double>{0.5, inf, -inf});
  w.write("x", inf);
  for (const DocumentFormat f : {DocumentFormat::kYaml, DocumentFormat::kJson}) {
    const std::string doc = w.str(f);
    const YamlReader r = YamlReader::parse(doc);
    EXPECT_EQ(r.numbers("sigma"), (std::vector<double>{0.5, inf, -inf})) << doc;
    EXPECT_EQ(r.number("x"), inf) << doc;
  }
  EXPECT_NE(w.str(DocumentFormat::kJson).find("1.0e+999"), std::string::npos);
  EXPECT_THROW(w.write("bad", std::vector<double>{std::nan("")}), std::invalid_argument);
}

TEST(YamlDocument, SaveWritesJsonForJsonFileNamesAndTheReaderDetectsIt) {
  TempDir dir;
  Eigen::MatrixXd m(2, 2);
  m << 1, -2.5, 1.0 / 3.0, 4e-300;
  YamlWriter w;
  w.write("M", m);
  w.begin_map("inner");
  w.write("name", std::string("it's \"quoted\""));
  w.end_map();
  w.save(dir.file("doc.json"));
  const std::string text = flexid::test::slurp(dir.file("doc.json"));
  EXPECT_EQ(text.find_first_not_of(" \n"), text.find('{')) << text;
  const YamlReader r = YamlReader::open(dir.file("doc.json"));
  EXPECT_TRUE(matrices_near(r.matrix("M"), m, 0.0));
  EXPECT_EQ(r.child("inner").text("name"), "it's \"quoted\"");
}

TEST(YamlDocument, TextWithQuotesBackslashesAndColonsRoundTripsAsValidYaml) {
  const std::string tricky = "the encoder's \"count\": C:\\rig\\log, 50 % \\'";
  YamlWriter w;
  w.write("t", tricky);
  const std::string doc = w.str();
  EXPECT_NE(doc.find("encoder's"), std::string::npos) << doc;  // no \' escape (invalid YAML)
  EXPECT_EQ(YamlReader::parse(doc).text("t"), tricky) << doc;
}

// Found by fuzz_documents: OpenCV's operator<< reads a leading bracket or brace of a text value
// as structure ("]0.1.0" threw, "{x" opened a map).
TEST(YamlDocument, TextStartingWithBracketsBracesOrColonsRoundTrips) {
  const std::vector<std::string> texts = {"]0.1.0", "}",  "{x",     "[a, b]",
                                          ":b",     "[:", "- item", "#no"};
  YamlWriter w;
  for (std::size_t i = 0; i < texts.size(); ++i) w.write("t" + std::to_string(i), texts[i]);
  w.write("list", texts);
  for (const DocumentFormat f : {DocumentFormat::kYaml, DocumentFormat::kJson}) {
    const YamlReader r = YamlReader::parse(w.str(f), "t.yaml");
    for (std::size_t i = 0; i < texts.size(); ++i)
      EXPECT_EQ(r.text("t" + std::to_string(i)), texts[i]);
    EXPECT_EQ(r.texts("list"), texts);
  }
}

// Found by fuzz_documents: OpenCV refuses to write a string longer than about 4 KiB ("The
// written string is too long"), so a sidecar with a long description loaded but could not be
// saved again. Long text, in a map and in a list, with every character class that needs an
// escape, round-trips in YAML and JSON; short text keeps OpenCV's spelling.
TEST(YamlDocument, TextLongerThanOpenCvsLineBufferRoundTripsInYamlAndJson) {
  std::string long_text;
  for (int i = 0; long_text.size() < 20000; ++i) {
    long_text +=
        "line " + std::to_string(i) + ": \"quoted\", back\\slash, tab\t, it's \xc3\xa9t\xc3\xa9\n";
  }
  long_text += std::string(1, '\x01') + "\x7f end";
  YamlWriter w;
  w.write("short", std::string("plain words"));
  w.begin_map("inner");
  w.write("description", long_text);
  w.end_map();
  w.write("list", std::vector<std::string>{"a", long_text, long_text + "2"});
  for (const DocumentFormat f : {DocumentFormat::kYaml, DocumentFormat::kJson}) {
    const std::string doc = w.str(f);
    EXPECT_EQ(doc.find("flexid_long_text_"), std::string::npos);
    const YamlReader r = YamlReader::parse(doc, "long.yaml");
    EXPECT_EQ(r.text("short"), "plain words");
    EXPECT_EQ(r.child("inner").text("description"), long_text);
    EXPECT_EQ(r.texts("list"), (std::vector<std::string>{"a", long_text, long_text + "2"}));
  }
  EXPECT_NE(w.str().find("short: plain words"), std::string::npos) << w.str().substr(0, 200);
}

TEST(YamlDocument, ReadsFilesWrittenByCvFileStorageWithDirectiveAndPlainSequenceMatrices) {
  const YamlReader r =
      YamlReader::parse("%YAML:1.0\n---\nK: [[1, 2], [3, 4]]\nv: [1, 2, 3]\nn: 5\n", "legacy.yaml");
  Eigen::MatrixXd k(2, 2);
  k << 1, 2, 3, 4;
  EXPECT_TRUE(matrices_near(r.matrix("K"), k, 0.0));
  EXPECT_EQ(r.matrix("v").rows(), 3);
  EXPECT_EQ(r.number("n"), 5.0);
}

TEST(YamlDocument, MissingKeyNamesFileKeyPathAndClosestKey) {
  const YamlReader r = YamlReader::parse("model:\n  Ts: 0.001\n  Aa: 1\n", "m.yaml");
  const std::string msg = error_of([&] { r.child("model").matrix("A"); });
  EXPECT_NE(msg.find("m.yaml: model.A"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing key 'A'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'Aa'"), std::string::npos) << msg;
}

TEST(YamlDocument, WrongTypeNamesKeyAndWhatWasExpected) {
  const YamlReader r = YamlReader::parse("Ts: fast\nN: 1.5\n", "m.yaml");
  const std::string msg = error_of([&] { r.number("Ts"); });
  EXPECT_NE(msg.find("m.yaml: Ts: expected a number, got text 'fast'"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { r.integer("N"); }).find("expected an integer"), std::string::npos);
}

TEST(YamlDocument, RejectsDuplicateAndNonIdentifierKeysAndNonFiniteValues) {
  YamlWriter w;
  w.write("a", 1.0);
  EXPECT_THROW(w.write("a", 2.0), std::invalid_argument);
  EXPECT_THROW(w.write("bad key", 2.0), std::invalid_argument);
  EXPECT_THROW(w.write("nan", std::nan("")), std::invalid_argument);
}

TEST(YamlDocument, SaveNeverReplacesAnExistingFileUnlessTold) {
  TempDir dir;
  const std::string path = dir.write("keep.yaml", "precious: 1\n");
  YamlWriter w;
  w.write("precious", 2.0);
  const std::string msg = error_of([&] { w.save(path); });
  EXPECT_NE(msg.find("refusing to overwrite"), std::string::npos) << msg;
  EXPECT_EQ(YamlReader::open(path).number("precious"), 1.0);
  w.save(path, /*overwrite=*/true);
  EXPECT_EQ(YamlReader::open(path).number("precious"), 2.0);
}

TEST(YamlDocument, UnreadableOrNonMapFilesAreReportedWithTheirName) {
  TempDir dir;
  EXPECT_NE(error_of([&] { YamlReader::open(dir.file("absent.yaml")); }).find("absent.yaml"),
            std::string::npos);
  const std::string seq = dir.write("seq.yaml", "- 1\n- 2\n");
  EXPECT_NE(error_of([&] { YamlReader::open(seq); }).find("seq.yaml"), std::string::npos);
}

TEST(LinearModelYaml, RoundTripsDiscreteModelWithNames) {
  TempDir dir;
  Eigen::MatrixXd a(2, 2), b(2, 1), c(1, 2), d(1, 1);
  a << 1.0, 1e-3, -0.3, 0.99;
  b << 0.0, 0.0307;
  c << 0.575, 0.9997;
  d << 0.0;
  model::LinearModel m(a, b, c, d, 1e-3);
  m.state_names = {"theta", "theta_dot"};
  m.input_names = {"torque_Nm"};
  m.output_names = {"tip_m"};
  YamlWriter w;
  write_linear_model(w, m);
  w.save(dir.file("g.yaml"));
  const model::LinearModel r = read_linear_model(YamlReader::open(dir.file("g.yaml")));
  EXPECT_TRUE(matrices_near(r.a(), a, 0.0));
  EXPECT_TRUE(matrices_near(r.b(), b, 0.0));
  EXPECT_TRUE(matrices_near(r.c(), c, 0.0));
  EXPECT_TRUE(matrices_near(r.d(), d, 0.0));
  EXPECT_EQ(r.sample_period_s(), 1e-3);
  EXPECT_EQ(r.state_names, m.state_names);
  EXPECT_EQ(r.input_names, m.input_names);
  EXPECT_EQ(r.output_names, m.output_names);
}

TEST(LinearModelYaml, NestedUnderKeyAlongsideOtherEntries) {
  Eigen::MatrixXd a = -Eigen::MatrixXd::Identity(3, 3);
  model::LinearModel m(a, Eigen::MatrixXd::Ones(3, 2), Eigen::MatrixXd::Ones(1, 3),
                       Eigen::MatrixXd::Zero(1, 2));
  YamlWriter w;
  w.write("fit_percent", 93.5);
  write_linear_model(w, m, "model");
  const YamlReader r = YamlReader::parse(w.str());
  const model::LinearModel back = read_linear_model(r, "model");
  EXPECT_TRUE(back.is_continuous());
  EXPECT_EQ(back.inputs(), 2);
  EXPECT_TRUE(matrices_near(back.a(), a, 0.0));
  EXPECT_EQ(r.number("fit_percent"), 93.5);
}

TEST(LinearModelYaml, InconsistentDimensionsNameTheMatrix) {
  const YamlReader r = YamlReader::parse(
      "states: 2\ninputs: 1\noutputs: 1\nTs: 0\nA: [[0, 1], [0, 0]]\nB: [0, 1, 2]\n"
      "C: [[1, 0]]\nD: [[0]]\n",
      "bad.yaml");
  const std::string msg = error_of([&] { read_linear_model(r); });
  EXPECT_NE(msg.find("bad.yaml: B: expected a 2x1 matrix"), std::string::npos) << msg;
}

TEST(ClosestKey, SuggestsTyposButNotUnrelatedWords) {
  const std::vector<std::string> keys = {"beam_length_m", "beam_width_m", "hub_radius_m"};
  EXPECT_EQ(closest_key("beam_lenght_m", keys), "beam_length_m");
  EXPECT_EQ(closest_key("hub_radius", keys), "hub_radius_m");
  EXPECT_EQ(closest_key("controller", keys), "");
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3);
  EXPECT_EQ(edit_distance("ab", "ba"), 1);
}

}  // namespace
}  // namespace flexid::datasets
