// The live view's server against a Boost.Beast WebSocket client written here: the Foxglove
// handshake, subscribing, the message frames' content, the refusals (subprotocol, origin,
// public address) and a client that stops reading, which loses messages while another client
// and the publisher go on.
#include <gtest/gtest.h>

#include <utility>  // before Boost 1.74's asio: its awaitable.hpp uses std::exchange
// clang-format off
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
// clang-format on
#include <atomic>
#include <chrono>
#include <cstring>
#include <functional>
#include <nlohmann/json.hpp>
#include <thread>

#include "flexid/live/server.hpp"

namespace flexid::live {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

struct Client {
  net::io_context ioc;
  websocket::stream<tcp::socket> ws{ioc};
  explicit Client(std::uint16_t port, const std::string& origin = {}) {
    tcp::resolver resolver(ioc);
    net::connect(ws.next_layer(), resolver.resolve("127.0.0.1", std::to_string(port)));
    ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
      req.set(http::field::sec_websocket_protocol, "foxglove.websocket.v1");
      if (!origin.empty()) req.set(http::field::origin, origin);
    }));
    ws.handshake("127.0.0.1:" + std::to_string(port), "/");
  }
  // The next text message as JSON.
  nlohmann::json text() {
    beast::flat_buffer b;
    ws.read(b);
    EXPECT_TRUE(ws.got_text());
    return nlohmann::json::parse(beast::buffers_to_string(b.data()));
  }
  std::string binary() {
    beast::flat_buffer b;
    ws.read(b);
    EXPECT_FALSE(ws.got_text());
    return beast::buffers_to_string(b.data());
  }
  void send(const std::string& s) {
    ws.text(true);
    ws.write(net::buffer(s));
  }
};

// The status line of a plain HTTP request (GET, or a WebSocket upgrade with the given headers).
std::pair<int, std::string> http_get(std::uint16_t port, const std::string& extra_headers = {}) {
  net::io_context ioc;
  tcp::socket s(ioc);
  tcp::resolver resolver(ioc);
  net::connect(s, resolver.resolve("127.0.0.1", std::to_string(port)));
  const std::string req =
      "GET / HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) + "\r\n" + extra_headers + "\r\n";
  net::write(s, net::buffer(req));
  beast::flat_buffer b;
  http::response<http::string_body> res;
  http::read(s, b, res);
  return {static_cast<int>(res.result_int()), res.body()};
}

void wait_for(const std::function<bool()>& ok) {
  for (int i = 0; i < 400 && !ok(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

TEST(LiveServer, HandshakesSubscribesAndDeliversMessageFrames) {
  Server server({.address = "127.0.0.1", .port = 0});
  const std::uint32_t ch = server.add_channel({0, "/rig/signals", "flexid.RigSignals", "{}"});
  Client c(server.port());
  EXPECT_EQ(c.ws.next_layer().is_open(), true);
  const auto info = c.text();
  EXPECT_EQ(info["op"], "serverInfo");
  const auto adv = c.text();
  ASSERT_EQ(adv["op"], "advertise");
  EXPECT_EQ(adv["channels"][0]["id"], ch);
  EXPECT_EQ(adv["channels"][0]["topic"], "/rig/signals");
  c.send(R"({"op":"subscribe","subscriptions":[{"id":42,"channelId":)" + std::to_string(ch) +
         "}]}");
  // The subscription is registered on the server's thread; publish until one arrives.
  std::string frame;
  std::thread reader([&] { frame = c.binary(); });
  wait_for([&] { return server.counters().clients == 1; });
  for (int i = 0; i < 200 && server.counters().messages_sent == 0; ++i) {
    server.message(ch, 123456789ULL, R"({"time_s":1.5})");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  reader.join();
  ASSERT_EQ(frame.size(), 13u + 14u);
  EXPECT_EQ(frame[0], '\x01');
  std::uint32_t sub = 0;
  std::uint64_t t = 0;
  std::memcpy(&sub, frame.data() + 1, 4);  // little endian, as this machine
  std::memcpy(&t, frame.data() + 5, 8);
  EXPECT_EQ(sub, 42u);
  EXPECT_EQ(t, 123456789ULL);
  EXPECT_EQ(frame.substr(13), R"({"time_s":1.5})");
}

TEST(LiveServer, AnswersWhatItDoesNotServeWithAStatusAndKeepsTheConnection) {
  Server server({.address = "127.0.0.1", .port = 0});
  Client c(server.port());
  EXPECT_EQ(c.text()["op"], "serverInfo");
  c.send(R"({"op":"advertise","channels":[{"id":1,"topic":"/cmd","encoding":"json"}]})");
  const auto st = c.text();
  EXPECT_EQ(st["op"], "status");
  EXPECT_NE(st["message"].get<std::string>().find("read-only"), std::string::npos);
  c.send("{not json");
  EXPECT_EQ(c.text()["level"], 2);
  c.ws.binary(true);
  c.ws.write(net::buffer(std::string("\x01\x00\x00\x00\x00", 5)));
  EXPECT_NE(c.text()["message"].get<std::string>().find("read-only"), std::string::npos);
  wait_for([&] { return server.counters().requests_refused == 2; });
  EXPECT_EQ(server.counters().requests_refused, 2u);
}

TEST(LiveServer, ServesThePageAndRefusesForeignOriginsAndOtherSubprotocols) {
  Server server({.address = "127.0.0.1", .port = 0});
  const auto [status, body] = http_get(server.port());
  EXPECT_EQ(status, 200);
  EXPECT_NE(body.find("flexid live view"), std::string::npos);
  EXPECT_NE(body.find("uPlot"), std::string::npos);
  const std::string upgrade =
      "Connection: Upgrade\r\nUpgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
  EXPECT_EQ(http_get(server.port(), upgrade).first, 400);  // no subprotocol
  EXPECT_EQ(http_get(server.port(), upgrade + "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n"
                                              "Origin: https://evil.example\r\n")
                .first,
            403);
  // The server's own page may connect, and Foxglove Studio's web app.
  Client own(server.port(), "http://127.0.0.1:" + std::to_string(server.port()));
  EXPECT_EQ(own.text()["op"], "serverInfo");
  Client studio(server.port(), "https://app.foxglove.dev");
  EXPECT_EQ(studio.text()["op"], "serverInfo");
  EXPECT_EQ(server.counters().connections_refused, 2u);
}

TEST(LiveServer, PublicAddressNeedsConsentAndBadSpecsAreRejected) {
  EXPECT_THROW(Server({.address = "0.0.0.0", .port = 0}), std::invalid_argument);
  EXPECT_TRUE(is_loopback_address("127.0.0.1"));
  EXPECT_TRUE(is_loopback_address("127.1.2.3"));
  EXPECT_TRUE(is_loopback_address("::1"));
  EXPECT_FALSE(is_loopback_address("0.0.0.0"));
  EXPECT_FALSE(is_loopback_address("192.168.1.2"));
  const ServerOptions o = parse_serve_address(":0", "--serve");
  EXPECT_EQ(o.address, "127.0.0.1");
  EXPECT_EQ(parse_serve_address("[::1]:8765", "--serve").port, 8765);
  for (const char* bad : {"8765", "127.0.0.1:", "127.0.0.1:99999", "h:1x", "[::1]8765"}) {
    EXPECT_THROW(parse_serve_address(bad, "--serve"), std::invalid_argument) << bad;
  }
}

// A client that stops reading (its TCP window fills) loses messages, counted; publishing never
// waits for it, and a client that reads gets every message. The publisher sends bursts of 50 kB
// (well inside a client's 256 kB queue) and lets the reading client catch up between them, so
// that the test holds on a loaded machine too.
TEST(LiveServer, AStalledClientLosesMessagesWhileTheOtherGetsEveryOne) {
  Server server({.address = "127.0.0.1", .port = 0, .client_queue_bytes = 256 * 1024});
  const std::uint32_t ch = server.add_channel({0, "/rig/signals", "flexid.RigSignals", "{}"});
  Client stalled(server.port()), reading(server.port());
  for (Client* c : {&stalled, &reading}) {
    c->text();
    c->text();
    c->send(R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":)" + std::to_string(ch) +
            "}]}");
  }
  wait_for([&] { return server.counters().clients == 2; });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // subscriptions registered
  const std::string payload(1000, 'x');
  const int n = 20000;  // 20 MB: far beyond the stalled client's queue and socket buffers
  std::atomic<int> received{0};
  std::thread reader([&] {
    try {
      for (int i = 0; i < n; ++i) {
        reading.binary();
        ++received;
      }
    } catch (const std::exception&) {  // closed below if a message never came
    }
  });
  double publish_s = 0.0;
  bool caught_up = true;
  for (int i = 0; i < n && caught_up; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    server.message(ch, i, payload);
    publish_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (i % 50 == 49) {
      for (int w = 0; w < 2000 && received.load() < i + 1; ++w) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      caught_up = received.load() == i + 1;
    }
  }
  if (!caught_up) {
    beast::error_code ignored;
    reading.ws.next_layer().close(ignored);
  }
  reader.join();
  EXPECT_TRUE(caught_up) << "the reading client got " << received.load() << " messages";
  EXPECT_EQ(received.load(), n);
  EXPECT_GT(server.counters().messages_dropped, 0u);
  // 20 000 calls that only post to the server's thread: never a wait for a client.
  EXPECT_LT(publish_s, 2.0);
}

}  // namespace
}  // namespace flexid::live
