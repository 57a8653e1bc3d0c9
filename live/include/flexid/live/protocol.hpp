#pragma once
// The live view's wire format: the Foxglove WebSocket protocol, version 1
// (subprotocol "foxglove.websocket.v1", https://github.com/foxglove/ws-protocol/blob/main/
// docs/spec.md), with JSON-encoded messages described by JSON Schema. flexid's own live page and
// Foxglove Studio both speak it. The server side only: text messages it sends, the binary
// message-data frame, and the parser of what a client may send. Pure functions, no sockets
// (live/server.hpp serves them), so the parser can be fuzzed (fuzz/fuzz_live_protocol.cpp).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "flexid/datasets/json_text.hpp"

namespace flexid::live {

inline constexpr std::string_view kSubprotocol = "foxglove.websocket.v1";

/// A topic the server offers: one JSON Schema, JSON messages.
struct Channel {
  std::uint32_t id = 0;
  std::string topic;        ///< "/rig/signals"
  std::string schema_name;  ///< "flexid.RigSignals"
  std::string schema;       ///< JSON Schema (a JSON document, sent as a string).
};

/// {"op":"serverInfo",...}: no capabilities (the view is read-only: no client publishing,
/// parameters or services), JSON the only encoding.
std::string server_info_json(std::string_view name, std::string_view session_id);
/// {"op":"advertise","channels":[...]}.
std::string advertise_json(const std::vector<Channel>& channels);
/// {"op":"status","level":0|1|2,"message":...}: 0 info, 1 warning, 2 error.
std::string status_json(int level, std::string_view message);

/// Binary message-data frame: opcode 0x01, uint32 subscription id, uint64 timestamp [ns]
/// (little endian), then the payload. Appends to out.
void append_message_frame(std::uint32_t subscription_id, std::uint64_t timestamp_ns,
                          std::string_view payload, std::string& out);

/// What a client's text message asks for.
struct ClientRequest {
  enum class Kind {
    kSubscribe,    ///< subscriptions: (subscription id, channel id) pairs.
    kUnsubscribe,  ///< subscription_ids.
    kRefused,      ///< A valid request the read-only view does not serve (op names it).
  };
  Kind kind = Kind::kRefused;
  std::string op;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> subscriptions;
  std::vector<std::uint32_t> subscription_ids;
};

/// Parses a client's text message. Throws std::invalid_argument saying what was expected for
/// anything that is not a JSON object with a string "op" and, for subscribe/unsubscribe, ids
/// that are integers in [0, 2^32). At most kMaxIdsPerRequest ids per request.
ClientRequest parse_client_request(std::string_view text);
inline constexpr std::size_t kMaxIdsPerRequest = 1024;

/// The payloads' JSON text: datasets' one writer (9 significant digits, non-finite as null).
using datasets::append_json_number;
using datasets::append_json_string;

}  // namespace flexid::live
