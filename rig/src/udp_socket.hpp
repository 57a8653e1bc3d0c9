#pragma once
// A UDP socket with kernel receive timestamps (SO_TIMESTAMPNS), RAII, every call checked.
// Private to rig/.
#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace flexid::rig::detail {

sockaddr_in resolve_ipv4(const std::string& host, int port);
std::string to_string(const sockaddr_in& a);
inline bool same_peer(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

class UdpSocket {
 public:
  UdpSocket() = default;
  /// Binds to host:port (port 0: ephemeral). Throws std::runtime_error naming the address.
  void bind(const std::string& host, int port);
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  UdpSocket(UdpSocket&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }

  int fd() const { return fd_; }
  int local_port() const;
  bool is_open() const { return fd_ >= 0; }
  void close();

  /// Waits up to timeout_ns (<= 0: no wait) for a datagram. Returns its size, 0 on timeout,
  /// -1 on error (errno set). receive_ns: kernel receive time (CLOCK_REALTIME).
  long receive(std::span<std::uint8_t> buf, sockaddr_in& from, std::int64_t& receive_ns,
               std::int64_t timeout_ns);
  /// Returns false on error (errno set); never blocks for long (the socket is non-blocking).
  bool send_to(std::span<const std::uint8_t> data, const sockaddr_in& to);

 private:
  int fd_ = -1;
};

}  // namespace flexid::rig::detail
