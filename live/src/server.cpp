#include "flexid/live/server.hpp"

#include <atomic>
#include <utility>  // before Boost 1.74's asio: its awaitable.hpp uses std::exchange
// clang-format off
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
// clang-format on
#include <chrono>
#include <deque>
#include <random>
#include <set>
#include <stdexcept>
#include <thread>
#include <unordered_map>

#include "flexid/report/web_assets.hpp"
#include "flexid/version.hpp"

namespace flexid::live {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

// Browsers send an Origin; a WebSocket from another site's page is refused (it could read the
// rig's data). Non-browser clients (Foxglove Studio desktop, scripts) send none.
const char* const kForeignOriginsAllowed[] = {"https://app.foxglove.dev",
                                              "https://studio.foxglove.dev"};

std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

bool lists_token(std::string_view header, std::string_view token) {
  std::size_t pos = 0;
  while (pos <= header.size()) {
    std::size_t comma = header.find(',', pos);
    if (comma == std::string_view::npos) comma = header.size();
    std::string_view item = header.substr(pos, comma - pos);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    if (item == token) return true;
    pos = comma + 1;
  }
  return false;
}

}  // namespace

bool is_loopback_address(std::string_view address) {
  if (address == "localhost") return true;
  boost::system::error_code ec;
  const net::ip::address a = net::ip::make_address(std::string(address), ec);
  return !ec && a.is_loopback();
}

ServerOptions parse_serve_address(std::string_view spec, std::string_view option) {
  const std::string what = std::string(option) + " '" + std::string(spec) + "'";
  std::string host, port;
  if (!spec.empty() && spec.front() == '[') {
    const std::size_t close = spec.find(']');
    if (close == std::string_view::npos || close + 1 >= spec.size() || spec[close + 1] != ':') {
      throw std::invalid_argument(what + ": expected [IPV6]:PORT");
    }
    host = spec.substr(1, close - 1);
    port = spec.substr(close + 2);
  } else {
    const std::size_t colon = spec.rfind(':');
    if (colon == std::string_view::npos) {
      throw std::invalid_argument(what + ": expected HOST:PORT (e.g. 127.0.0.1:8765; port 0: any)");
    }
    host = spec.substr(0, colon);
    port = spec.substr(colon + 1);
  }
  if (host.empty()) host = "127.0.0.1";
  if (port.empty() || port.size() > 5 ||
      port.find_first_not_of("0123456789") != std::string::npos || std::stoul(port) > 65535) {
    throw std::invalid_argument(what + ": expected a port number 0-65535 after the colon");
  }
  ServerOptions o;
  o.address = host == "localhost" ? "127.0.0.1" : host;
  o.port = static_cast<std::uint16_t>(std::stoul(port));
  return o;
}

std::string live_page() {
  std::string page =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
      "<meta name=\"generator\" content=\"flexid " FLEXID_VERSION
      "\">\n"
      "<title>flexid live view</title>\n<style>\n";
  page += report::web::uplot_css();
  page +=
      "\nbody{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1em auto;"
      "max-width:1400px;padding:0 1em;color:#222;background:#fff;font-size:14px}"
      "h1{font-size:1.4em;margin:0.2em 0}"
      "#panel{display:flex;flex-wrap:wrap;gap:0.6em 2em;margin:0.6em 0;font-variant-numeric:"
      "tabular-nums}#panel div{min-width:10em}#panel b{display:block;font-size:0.8em;color:#666;"
      "font-weight:600}#panel span{font-size:1.25em}"
      ".state-running{color:#1d6b1d}.state-tripped{color:#b00020;font-weight:700}"
      ".state-stopped{color:#555}"
      "#plots{display:grid;grid-template-columns:repeat(auto-fit,minmax(560px,1fr));gap:0.8em}"
      "#messages{font-size:0.9em;color:#8a4b00;min-height:1.2em}"
      ".u-legend{font-size:13px!important}.u-title{font-size:15px!important}\n"
      "</style>\n</head>\n<body>\n<h1>flexid live view</h1>\n"
      "<div id=\"panel\">"
      "<div><b>connection</b><span id=\"live-connection\">connecting</span></div>"
      "<div><b>time [s]</b><span id=\"live-time\">-</span></div>"
      "<div><b>state</b><span id=\"live-state\">-</span></div>"
      "<div><b>trip</b><span id=\"live-trip\">-</span></div>"
      "<div><b>deadline misses</b><span id=\"live-misses\">-</span></div>"
      "<div><b>max latency [us]</b><span id=\"live-latency\">-</span></div>"
      "<div><b>samples</b><span id=\"live-samples\">-</span></div>"
      "<div><b>RLS modes [Hz] (damping)</b><span id=\"live-modes\">-</span></div>"
      "<div><b>trace P</b><span id=\"live-trace\">-</span></div>"
      "</div>\n<div id=\"messages\"></div>\n<div id=\"plots\"></div>\n<script>\n";
  page += report::web::uplot_js();
  page += "\n</script>\n<script>\n";
  page += report::web::live_js();
  page += "\n</script>\n</body>\n</html>\n";
  return page;
}

namespace {
struct WsSession;
}  // namespace

struct Server::Impl {
  explicit Impl(const ServerOptions& o) : options(o), page(live_page()) {
    std::random_device rd;
    session_id = std::to_string(rd()) + std::to_string(rd());
  }

  ServerOptions options;
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::thread thread;
  std::string page, session_id;
  // Server thread only:
  std::vector<Channel> channels;
  std::set<std::shared_ptr<WsSession>> sessions;
  // Any thread:
  std::atomic<std::uint32_t> next_channel{1};
  std::atomic<int> clients{0};
  std::atomic<std::size_t> posted_bytes{0};
  std::atomic<std::uint64_t> connections{0}, http_requests{0}, sent{0}, dropped{0}, refused{0},
      connections_refused{0}, handler_errors{0};
  std::uint16_t port = 0;  ///< The bound port (set before the server thread starts).

  void accept();
  void deliver(std::uint32_t channel, std::uint64_t time_ns, const std::string& payload);
};

namespace {

// One WebSocket client: the Foxglove protocol's server side, with a bounded send queue.
struct WsSession : std::enable_shared_from_this<WsSession> {
  WsSession(tcp::socket socket, Server::Impl& server) : ws(std::move(socket)), srv(server) {}

  websocket::stream<beast::tcp_stream> ws;
  Server::Impl& srv;
  http::request<http::string_body> request;
  beast::flat_buffer read_buffer;
  struct Out {
    std::shared_ptr<const std::string> data;
    bool text;
  };
  std::deque<Out> queue;
  Out in_flight;                 ///< The frame async_write is sending: owned until it completes.
  std::size_t queued_bytes = 0;  ///< Queued and in flight.
  bool writing = false, open = false;
  std::unordered_map<std::uint32_t, std::uint32_t> subscriptions;  // subscription -> channel

  void start(http::request<http::string_body> req) {
    request = std::move(req);
    ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws.set_option(websocket::stream_base::decorator([](websocket::response_type& res) {
      res.set(http::field::sec_websocket_protocol, std::string(kSubprotocol));
      res.set(http::field::server, "flexid " FLEXID_VERSION);
    }));
    ws.read_message_max(64 * 1024);
    ws.async_accept(request,
                    [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  void on_accept(beast::error_code ec) {
    if (ec) return;
    open = true;
    srv.sessions.insert(shared_from_this());
    srv.clients.fetch_add(1);
    srv.connections.fetch_add(1);
    send_text(server_info_json(srv.options.name, srv.session_id));
    if (!srv.channels.empty()) send_text(advertise_json(srv.channels));
    read();
  }

  void read() {
    ws.async_read(read_buffer, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->on_read(ec);
    });
  }

  void on_read(beast::error_code ec) {
    if (ec) {
      close();
      return;
    }
    if (ws.got_text()) {
      const std::string text = beast::buffers_to_string(read_buffer.data());
      read_buffer.consume(read_buffer.size());
      handle(text);
    } else {
      read_buffer.consume(read_buffer.size());
      srv.refused.fetch_add(1);
      send_text(status_json(2,
                            "flexid's live view is read-only: binary client messages "
                            "(client publishing, service calls) are not served"));
    }
    read();
  }

  void handle(const std::string& text) {
    try {
      const ClientRequest r = parse_client_request(text);
      switch (r.kind) {
        case ClientRequest::Kind::kSubscribe:
          for (const auto& [sub, channel] : r.subscriptions) {
            const bool known = std::any_of(srv.channels.begin(), srv.channels.end(),
                                           [&](const Channel& c) { return c.id == channel; });
            if (!known) {
              send_text(status_json(1, "subscribe: no channel " + std::to_string(channel)));
            } else if (subscriptions.size() >= 256 && !subscriptions.count(sub)) {
              send_text(status_json(1, "subscribe: at most 256 subscriptions per client"));
            } else {
              subscriptions[sub] = channel;
            }
          }
          break;
        case ClientRequest::Kind::kUnsubscribe:
          for (const std::uint32_t sub : r.subscription_ids) subscriptions.erase(sub);
          break;
        case ClientRequest::Kind::kRefused:
          srv.refused.fetch_add(1);
          send_text(
              status_json(1, "flexid's live view is read-only: '" + r.op + "' is not served"));
          break;
      }
    } catch (const std::invalid_argument& e) {
      send_text(status_json(2, e.what()));
    }
  }

  void send_text(std::string s) {
    enqueue(std::make_shared<const std::string>(std::move(s)), true);
  }

  void send_message(std::uint32_t channel, std::uint64_t time_ns, const std::string& payload) {
    for (const auto& [sub, ch] : subscriptions) {
      if (ch != channel) continue;
      const std::size_t size = 13 + payload.size();
      // A client that does not read (a stalled tab, a slow link) fills its own queue: its
      // messages are dropped and counted; the rig and the other clients never wait for it.
      if (queued_bytes + size > srv.options.client_queue_bytes) {
        srv.dropped.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      auto frame = std::make_shared<std::string>();
      append_message_frame(sub, time_ns, payload, *frame);
      enqueue(std::move(frame), false);
    }
  }

  void enqueue(std::shared_ptr<const std::string> data, bool text) {
    if (!open) return;
    queued_bytes += data->size();
    queue.push_back({std::move(data), text});
    if (!writing) write();
  }

  void write() {
    writing = true;
    in_flight = std::move(queue.front());
    queue.pop_front();
    ws.text(in_flight.text);
    ws.async_write(
        net::buffer(*in_flight.data),
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_write(ec); });
  }

  void on_write(beast::error_code ec) {
    writing = false;
    const Out done = std::move(in_flight);
    in_flight = {};
    if (ec || !open) {
      close();
      return;
    }
    if (!done.text) srv.sent.fetch_add(1, std::memory_order_relaxed);
    queued_bytes -= done.data->size();
    if (!queue.empty()) write();
  }

  // Idempotent; a write in flight keeps its buffer (in_flight) until it completes.
  void close() {
    if (!open) return;
    open = false;
    queue.clear();
    queued_bytes = 0;
    srv.clients.fetch_sub(1);
    srv.sessions.erase(shared_from_this());
  }

  void shutdown() {
    beast::error_code ignored;
    beast::get_lowest_layer(ws).socket().close(ignored);
    close();
  }
};

// One HTTP request: the live page, or the upgrade to a WebSocket session.
struct HttpSession : std::enable_shared_from_this<HttpSession> {
  HttpSession(tcp::socket socket, Server::Impl& server) : stream(std::move(socket)), srv(server) {
    parser.header_limit(16 * 1024);
    parser.body_limit(4 * 1024);
  }

  beast::tcp_stream stream;
  Server::Impl& srv;
  beast::flat_buffer buffer;
  http::request_parser<http::string_body> parser;
  std::shared_ptr<http::response<http::string_body>> response;

  void run() {
    stream.expires_after(std::chrono::seconds(15));
    http::async_read(
        stream, buffer, parser,
        [self = shared_from_this()](beast::error_code ec, std::size_t) { self->on_read(ec); });
  }

  // Why a WebSocket is refused, or empty.
  std::string refusal(const http::request<http::string_body>& req, http::status& status) const {
    status = http::status::bad_request;
    if (!lists_token(sv(req[http::field::sec_websocket_protocol]), kSubprotocol)) {
      return "expected the WebSocket subprotocol foxglove.websocket.v1";
    }
    const std::string_view origin = sv(req[http::field::origin]);
    if (!origin.empty()) {
      const std::string own = "http://" + std::string(sv(req[http::field::host]));
      bool ok = origin == own;
      for (const char* allowed : kForeignOriginsAllowed) ok = ok || origin == allowed;
      if (!ok) {
        status = http::status::forbidden;
        return "WebSocket from origin " + std::string(origin) +
               " refused (only this server's "
               "own page and Foxglove Studio may connect)";
      }
    }
    if (srv.clients.load() >= srv.options.max_clients) {
      status = http::status::service_unavailable;
      return "too many live-view clients (" + std::to_string(srv.options.max_clients) + ")";
    }
    return {};
  }

  void on_read(beast::error_code ec) {
    if (ec) return;
    srv.http_requests.fetch_add(1);
    const http::request<http::string_body>& req = parser.get();
    if (websocket::is_upgrade(req)) {
      http::status status;
      const std::string why = refusal(req, status);
      if (!why.empty()) {
        srv.connections_refused.fetch_add(1);
        respond(status, why + "\n", "text/plain; charset=utf-8");
        return;
      }
      stream.expires_never();
      auto session = std::make_shared<WsSession>(stream.release_socket(), srv);
      session->start(parser.release());
      return;
    }
    if (req.method() != http::verb::get && req.method() != http::verb::head) {
      respond(http::status::method_not_allowed, "the live view only serves GET\n",
              "text/plain; charset=utf-8");
      return;
    }
    const std::string_view target = sv(req.target());
    if (target == "/" || target == "/index.html") {
      respond(http::status::ok, srv.page, "text/html; charset=utf-8");
    } else {
      respond(http::status::not_found, "not found (the live view is at /)\n",
              "text/plain; charset=utf-8");
    }
  }

  void respond(http::status status, std::string body, const char* type) {
    response = std::make_shared<http::response<http::string_body>>(status, parser.get().version());
    response->set(http::field::server, "flexid " FLEXID_VERSION);
    response->set(http::field::content_type, type);
    response->set(http::field::cache_control, "no-store");
    response->set("X-Content-Type-Options", "nosniff");
    // The page runs only its own inline scripts and connects only to this server.
    response->set("Content-Security-Policy",
                  "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
                  "connect-src 'self'; img-src data:");
    if (parser.get().method() != http::verb::head) response->body() = std::move(body);
    response->prepare_payload();
    response->keep_alive(false);
    http::async_write(stream, *response,
                      [self = shared_from_this()](beast::error_code, std::size_t) {
                        beast::error_code ignored;
                        self->stream.socket().shutdown(tcp::socket::shutdown_send, ignored);
                      });
  }
};

}  // namespace

void Server::Impl::accept() {
  acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted) return;
    if (!ec) std::make_shared<HttpSession>(std::move(socket), *this)->run();
    accept();
  });
}

void Server::Impl::deliver(std::uint32_t channel, std::uint64_t time_ns,
                           const std::string& payload) {
  // Copy: a session that fails while sending leaves the set.
  const std::vector<std::shared_ptr<WsSession>> now(sessions.begin(), sessions.end());
  for (const auto& s : now) s->send_message(channel, time_ns, payload);
}

Server::Server(const ServerOptions& options) : impl_(std::make_unique<Impl>(options)) {
  if (!is_loopback_address(options.address) && !options.allow_public) {
    throw std::invalid_argument("--serve " + options.address +
                                ": not a loopback address; the live view would be reachable "
                                "from the network: add --serve-public to allow it");
  }
  boost::system::error_code ec;
  const net::ip::address address = net::ip::make_address(options.address, ec);
  if (ec) {
    throw std::invalid_argument("--serve " + options.address +
                                ": expected an IP address (127.0.0.1, ::1, 0.0.0.0, ...)");
  }
  const tcp::endpoint endpoint(address, options.port);
  auto& a = impl_->acceptor;
  a.open(endpoint.protocol(), ec);
  if (!ec) a.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) a.bind(endpoint, ec);
  if (!ec) a.listen(net::socket_base::max_listen_connections, ec);
  if (ec) {
    throw std::runtime_error("live view: cannot listen on " + options.address + ":" +
                             std::to_string(options.port) + ": " + ec.message());
  }
  impl_->port = a.local_endpoint().port();
  impl_->accept();
  impl_->thread = std::thread([impl = impl_.get()] {
    // A handler that throws (none should: requests are parsed with their errors caught) must
    // not take the process, and the rig, down with it: the server goes on.
    for (;;) {
      try {
        impl->ioc.run();
        return;
      } catch (const std::exception&) {
        impl->handler_errors.fetch_add(1);
      }
    }
  });
}

Server::~Server() {
  Impl* impl = impl_.get();
  net::post(impl->ioc, [impl] {
    beast::error_code ignored;
    impl->acceptor.close(ignored);
    const std::vector<std::shared_ptr<WsSession>> now(impl->sessions.begin(), impl->sessions.end());
    for (const auto& s : now) s->shutdown();
    impl->sessions.clear();
    impl->ioc.stop();
  });
  if (impl->thread.joinable()) impl->thread.join();
}

std::uint16_t Server::port() const { return impl_->port; }

std::string Server::url() const {
  const std::string host = impl_->options.address.find(':') != std::string::npos
                               ? "[" + impl_->options.address + "]"
                               : impl_->options.address;
  return "http://" + host + ":" + std::to_string(port()) + "/";
}

std::string Server::websocket_url() const {
  const std::string page = url();
  return "ws" + page.substr(4, page.size() - 5);  // http://H:P/ -> ws://H:P
}

std::uint32_t Server::add_channel(const Channel& channel) {
  Channel c = channel;
  c.id = impl_->next_channel.fetch_add(1);
  Impl* impl = impl_.get();
  net::post(impl->ioc, [impl, c] {
    impl->channels.push_back(c);
    const std::string advertise = advertise_json({c});
    const std::vector<std::shared_ptr<WsSession>> now(impl->sessions.begin(), impl->sessions.end());
    for (const auto& s : now) s->send_text(advertise);
  });
  return c.id;
}

void Server::message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) {
  Impl* impl = impl_.get();
  if (impl->clients.load(std::memory_order_relaxed) == 0) return;  // nobody to send to
  // The server thread itself may fall behind (it never should at these rates): beyond 16 MiB
  // of posted messages, drop and count rather than grow.
  const std::size_t size = json.size();
  if (impl->posted_bytes.load(std::memory_order_relaxed) + size > (16u << 20)) {
    impl->dropped.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  impl->posted_bytes.fetch_add(size, std::memory_order_relaxed);
  net::post(impl->ioc, [impl, channel, time_ns, payload = std::string(json)] {
    impl->posted_bytes.fetch_sub(payload.size(), std::memory_order_relaxed);
    impl->deliver(channel, time_ns, payload);
  });
}

ServerCounters Server::counters() const {
  const Impl& i = *impl_;
  ServerCounters c;
  c.connections = i.connections.load();
  c.clients = static_cast<std::uint64_t>(std::max(0, i.clients.load()));
  c.http_requests = i.http_requests.load();
  c.messages_sent = i.sent.load();
  c.messages_dropped = i.dropped.load();
  c.requests_refused = i.refused.load();
  c.connections_refused = i.connections_refused.load();
  return c;
}

}  // namespace flexid::live
