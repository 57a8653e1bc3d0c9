#pragma once
// The live view's server (docs/live.md): HTTP and WebSocket on one port, on its own thread
// (Boost.Beast). GET / serves the live page (live_page()); a WebSocket that asks for the
// subprotocol foxglove.websocket.v1 gets the Foxglove protocol (live/protocol.hpp), so the
// page and Foxglove Studio connect alike. Read-only: no capability is advertised and every
// client request other than subscribe/unsubscribe is answered with a status message and
// ignored; nothing a client sends reaches the rig. publish() never blocks: a client whose
// queue is full (a stalled or slow browser) loses messages, counted, and nobody else does.
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "flexid/live/protocol.hpp"
#include "flexid/live/topics.hpp"

namespace flexid::live {

struct ServerOptions {
  std::string address = "127.0.0.1";
  std::uint16_t port = 0;  ///< 0: a free port (port() tells which).
  /// Needed for an address other than loopback: the data then leave the machine.
  bool allow_public = false;
  std::size_t client_queue_bytes = 4u << 20;  ///< Per client, before messages are dropped.
  int max_clients = 16;
  std::string name = "flexid";  ///< serverInfo's name.
};

struct ServerCounters {
  std::uint64_t connections = 0;  ///< WebSocket clients accepted so far.
  std::uint64_t clients = 0;      ///< Connected now.
  std::uint64_t http_requests = 0;
  std::uint64_t messages_sent = 0;        ///< Message frames written to a client.
  std::uint64_t messages_dropped = 0;     ///< Message frames dropped for a full client queue.
  std::uint64_t requests_refused = 0;     ///< Client requests the read-only view does not serve.
  std::uint64_t connections_refused = 0;  ///< Wrong subprotocol, foreign origin, too many.
};

/// "127.0.0.1" and the rest of 127/8, "::1", "localhost".
bool is_loopback_address(std::string_view address);

/// Splits "HOST:PORT" ("[::1]:8765", ":0" = loopback, any port). Throws std::invalid_argument
/// naming `option` and what was expected.
ServerOptions parse_serve_address(std::string_view spec, std::string_view option);

/// The page GET / serves: uPlot and report/web/flexid-live.js inlined, so it works offline.
std::string live_page();

class Server : public MessageSink {
 public:
  /// Binds and starts serving. Throws std::invalid_argument for a public address without
  /// allow_public, std::runtime_error naming the address when it cannot bind.
  explicit Server(const ServerOptions& options);
  ~Server() override;
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const;
  std::string url() const;            ///< http://ADDRESS:PORT/ (the page)
  std::string websocket_url() const;  ///< ws://ADDRESS:PORT (Foxglove Studio)

  /// MessageSink: channels are advertised to clients connected now and later; message() posts
  /// to the server's thread and returns (thread-safe, never blocks on a client).
  std::uint32_t add_channel(const Channel& channel) override;
  void message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) override;

  ServerCounters counters() const;

  struct Impl;  ///< Defined in server.cpp (Beast stays out of this header).

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace flexid::live
