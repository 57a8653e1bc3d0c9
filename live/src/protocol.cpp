#include "flexid/live/protocol.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace flexid::live {

std::string server_info_json(std::string_view name, std::string_view session_id) {
  std::string s = "{\"op\":\"serverInfo\",\"name\":";
  append_json_string(s, name);
  s += ",\"capabilities\":[],\"supportedEncodings\":[\"json\"],\"metadata\":{},\"sessionId\":";
  append_json_string(s, session_id);
  return s + "}";
}

std::string advertise_json(const std::vector<Channel>& channels) {
  std::string s = "{\"op\":\"advertise\",\"channels\":[";
  for (std::size_t i = 0; i < channels.size(); ++i) {
    const Channel& c = channels[i];
    if (i) s += ',';
    s += "{\"id\":" + std::to_string(c.id) + ",\"topic\":";
    append_json_string(s, c.topic);
    s += ",\"encoding\":\"json\",\"schemaName\":";
    append_json_string(s, c.schema_name);
    s += ",\"schemaEncoding\":\"jsonschema\",\"schema\":";
    append_json_string(s, c.schema);
    s += '}';
  }
  return s + "]}";
}

std::string status_json(int level, std::string_view message) {
  std::string s = "{\"op\":\"status\",\"level\":" + std::to_string(level) + ",\"message\":";
  append_json_string(s, message);
  return s + "}";
}

void append_message_frame(std::uint32_t subscription_id, std::uint64_t timestamp_ns,
                          std::string_view payload, std::string& out) {
  out.reserve(out.size() + 13 + payload.size());
  out += static_cast<char>(0x01);
  for (int b = 0; b < 4; ++b) out += static_cast<char>((subscription_id >> (8 * b)) & 0xff);
  for (int b = 0; b < 8; ++b) out += static_cast<char>((timestamp_ns >> (8 * b)) & 0xff);
  out.append(payload);
}

namespace {

std::uint32_t id_of(const nlohmann::json& v, const char* what) {
  if (!v.is_number_integer() && !v.is_number_unsigned()) {
    throw std::invalid_argument(std::string(what) + ": expected an integer id, got " +
                                std::string(v.type_name()));
  }
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > 0xffffffffULL) throw std::invalid_argument(std::string(what) + ": id above 2^32-1");
    return static_cast<std::uint32_t>(u);
  }
  const auto i = v.get<std::int64_t>();
  if (i < 0 || i > 0xffffffffLL) {
    throw std::invalid_argument(std::string(what) + ": id outside [0, 2^32-1]");
  }
  return static_cast<std::uint32_t>(i);
}

const nlohmann::json& array_field(const nlohmann::json& j, const char* key, const char* op) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array()) {
    throw std::invalid_argument(std::string(op) + ": expected an array \"" + key + "\"");
  }
  if (it->size() > kMaxIdsPerRequest) {
    throw std::invalid_argument(std::string(op) + ": more than " +
                                std::to_string(kMaxIdsPerRequest) + " entries in \"" + key + "\"");
  }
  return *it;
}

}  // namespace

ClientRequest parse_client_request(std::string_view text) {
  // Depth-limited: the parser's callback refuses nesting deeper than a request needs, so a
  // hostile client cannot make the parse recurse without bound.
  constexpr int kMaxDepth = 8;
  const nlohmann::json::parser_callback_t limit = [](int d, nlohmann::json::parse_event_t,
                                                     nlohmann::json&) {
    if (d > kMaxDepth) throw std::invalid_argument("client message: nested deeper than 8 levels");
    return true;
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end(), limit);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("client message: expected JSON (") + e.what() + ")");
  }
  if (!j.is_object()) throw std::invalid_argument("client message: expected a JSON object");
  const auto op_it = j.find("op");
  if (op_it == j.end() || !op_it->is_string()) {
    throw std::invalid_argument("client message: expected a string \"op\"");
  }
  ClientRequest r;
  r.op = op_it->get<std::string>();
  if (r.op == "subscribe") {
    r.kind = ClientRequest::Kind::kSubscribe;
    for (const auto& s : array_field(j, "subscriptions", "subscribe")) {
      if (!s.is_object() || !s.contains("id") || !s.contains("channelId")) {
        throw std::invalid_argument("subscribe: expected {\"id\":..,\"channelId\":..} entries");
      }
      r.subscriptions.emplace_back(id_of(s["id"], "subscribe"), id_of(s["channelId"], "subscribe"));
    }
  } else if (r.op == "unsubscribe") {
    r.kind = ClientRequest::Kind::kUnsubscribe;
    for (const auto& s : array_field(j, "subscriptionIds", "unsubscribe")) {
      r.subscription_ids.push_back(id_of(s, "unsubscribe"));
    }
  } else {
    r.kind = ClientRequest::Kind::kRefused;
  }
  return r;
}

}  // namespace flexid::live
