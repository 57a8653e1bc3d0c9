#pragma once
// A UDP socket with kernel receive timestamps (SO_TIMESTAMPNS), RAII, every call checked.
// Private to rig/.
#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace flexid::rig::detail {

/// Throws std::invalid_argument unless 1 <= port <= 65535 (0 too when allow_zero: ephemeral).
void check_port(int port, const std::string& what, bool allow_zero);
sockaddr_in resolve_ipv4(const std::string& host, int port);
/// The local address the kernel would send from to reach `peer` (the interface that routes to
/// it), found by connecting a throw-away UDP socket. Throws std::runtime_error.
std::string route_source_address(const sockaddr_in& peer);
bool is_loopback(const sockaddr_in& a);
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

  enum class Rx {
    kDatagram,  ///< size holds the datagram's real length (may be 0, may exceed buf).
    kTimeout,   ///< Nothing arrived within the timeout.
    kError,     ///< errno set.
  };
  /// Waits up to timeout_ns (<= 0: no wait) for a datagram. receive_ns: kernel receive time
  /// (CLOCK_REALTIME). A zero-length datagram is a datagram, never a timeout.
  Rx receive(std::span<std::uint8_t> buf, std::size_t& size, sockaddr_in& from,
             std::int64_t& receive_ns, std::int64_t timeout_ns);
  /// Returns false on error (errno set); never blocks for long (the socket is non-blocking).
  bool send_to(std::span<const std::uint8_t> data, const sockaddr_in& to);

 private:
  int fd_ = -1;
};

}  // namespace flexid::rig::detail
