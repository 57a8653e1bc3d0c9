// The Foxglove WebSocket protocol's server side against the spec
// (github.com/foxglove/ws-protocol docs/spec.md): the frames' bytes and the client-request
// parser, hostile requests included.
#include "flexid/live/protocol.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace flexid::live {
namespace {

TEST(MessageFrame, IsOpcodeOneThenLittleEndianSubscriptionAndTimestampThenPayload) {
  std::string frame;
  append_message_frame(0x01020304u, 0x1122334455667788ULL, "{\"a\":1}", frame);
  ASSERT_EQ(frame.size(), 1u + 4u + 8u + 7u);
  const auto b = [&](std::size_t i) { return static_cast<unsigned char>(frame[i]); };
  EXPECT_EQ(b(0), 0x01);
  EXPECT_EQ(b(1), 0x04);
  EXPECT_EQ(b(4), 0x01);
  EXPECT_EQ(b(5), 0x88);
  EXPECT_EQ(b(12), 0x11);
  EXPECT_EQ(frame.substr(13), "{\"a\":1}");
}

TEST(ServerMessages, AreTheSpecsJsonObjectsWithNoCapabilities) {
  const auto info = nlohmann::json::parse(server_info_json("flexid", "s1"));
  EXPECT_EQ(info["op"], "serverInfo");
  EXPECT_TRUE(info["capabilities"].empty());  // read-only: no clientPublish, services, ...
  EXPECT_EQ(info["supportedEncodings"], nlohmann::json::array({"json"}));
  const auto adv = nlohmann::json::parse(
      advertise_json({{3, "/rig/signals", "flexid.RigSignals", "{\"type\":\"object\"}"}}));
  EXPECT_EQ(adv["op"], "advertise");
  ASSERT_EQ(adv["channels"].size(), 1u);
  EXPECT_EQ(adv["channels"][0]["id"], 3);
  EXPECT_EQ(adv["channels"][0]["encoding"], "json");
  EXPECT_EQ(adv["channels"][0]["schemaEncoding"], "jsonschema");
  // The schema travels as a string holding JSON.
  EXPECT_EQ(nlohmann::json::parse(adv["channels"][0]["schema"].get<std::string>())["type"],
            "object");
  const auto st = nlohmann::json::parse(status_json(1, "read-only \"x\"\n"));
  EXPECT_EQ(st["level"], 1);
  EXPECT_EQ(st["message"], "read-only \"x\"\n");
}

TEST(ParseClientRequest, ReadsSubscribeAndUnsubscribe) {
  const ClientRequest s = parse_client_request(
      R"({"op":"subscribe","subscriptions":[{"id":0,"channelId":1},{"id":7,"channelId":3}]})");
  EXPECT_EQ(s.kind, ClientRequest::Kind::kSubscribe);
  ASSERT_EQ(s.subscriptions.size(), 2u);
  EXPECT_EQ(s.subscriptions[1], std::make_pair(7u, 3u));
  const ClientRequest u =
      parse_client_request(R"({"op":"unsubscribe","subscriptionIds":[7,4294967295]})");
  EXPECT_EQ(u.kind, ClientRequest::Kind::kUnsubscribe);
  EXPECT_EQ(u.subscription_ids, (std::vector<std::uint32_t>{7u, 4294967295u}));
}

TEST(ParseClientRequest, RefusesWhatAReadOnlyViewDoesNotServe) {
  for (const char* op : {"advertise", "setParameters", "callService", "fetchAsset"}) {
    const ClientRequest r = parse_client_request(std::string("{\"op\":\"") + op + "\"}");
    EXPECT_EQ(r.kind, ClientRequest::Kind::kRefused) << op;
    EXPECT_EQ(r.op, op);
  }
}

TEST(ParseClientRequest, RejectsMalformedRequestsSayingWhatWasExpected) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not json", "expected JSON"},
      {"[1,2]", "expected a JSON object"},
      {R"({"op":3})", "expected a string \"op\""},
      {R"({"op":"subscribe"})", "expected an array \"subscriptions\""},
      {R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":1}]})", "outside [0, 2^32-1]"},
      {R"({"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":1}]})", "above 2^32-1"},
      {R"({"op":"subscribe","subscriptions":[{"id":1.5,"channelId":1}]})", "expected an integer"},
      {R"({"op":"subscribe","subscriptions":[3]})", "entries"},
      {R"({"op":"unsubscribe","subscriptionIds":["1"]})", "expected an integer"},
      {R"({"op":"x","a":[[[[[[[[[[1]]]]]]]]]]})", "nested deeper"},
  };
  for (const auto& [text, expected] : cases) {
    try {
      parse_client_request(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos)
          << text << " -> " << e.what();
    }
  }
  std::string many = R"({"op":"unsubscribe","subscriptionIds":[)";
  for (std::size_t i = 0; i <= kMaxIdsPerRequest; ++i) many += (i ? ",1" : "1");
  EXPECT_THROW(parse_client_request(many + "]}"), std::invalid_argument);
}

TEST(JsonNumbers, KeepNineDigitsAndWriteNonFiniteAsNull) {
  std::string s;
  append_json_number(s, 3.14159265358979);
  s += ',';
  append_json_number(s, std::nan(""));
  EXPECT_EQ(s, "3.14159265,null");
  std::string t;
  append_json_string(t, "a\"<\x01");
  EXPECT_EQ(t, "\"a\\\"\\u003c\\u0001\"");
}

}  // namespace
}  // namespace flexid::live
