#include "udp_socket.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "time_util.hpp"

namespace flexid::rig::detail {

void check_port(int port, const std::string& what, bool allow_zero) {
  if (port < (allow_zero ? 0 : 1) || port > 65535) {
    throw std::invalid_argument(what + ": port " + std::to_string(port) + " is outside " +
                                (allow_zero ? "0..65535 (0: any free port)" : "1..65535"));
  }
}

bool is_loopback(const sockaddr_in& a) { return (ntohl(a.sin_addr.s_addr) >> 24) == 127; }

std::string route_source_address(const sockaddr_in& peer) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw std::runtime_error(std::string("socket(): ") + std::strerror(errno));
  // connect() on UDP sends nothing: it only asks the routing table for the source address.
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&peer), sizeof peer) != 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("no route to " + to_string(peer) + ": " + std::strerror(e));
  }
  sockaddr_in local{};
  socklen_t len = sizeof local;
  const int rc = ::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len);
  const int e = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error(std::string("getsockname(): ") + std::strerror(e));
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &local.sin_addr, buf, sizeof buf);
  return buf;
}

sockaddr_in resolve_ipv4(const std::string& host, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) == 1) return a;
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int rc = getaddrinfo(host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || res == nullptr) {
    throw std::runtime_error("cannot resolve host '" + host + "': " + gai_strerror(rc));
  }
  a.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  freeaddrinfo(res);
  return a;
}

std::string to_string(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(a.sin_port));
}

void UdpSocket::bind(const std::string& host, int port) {
  close();
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("socket(): ") + std::strerror(errno));
  const int one = 1;
  if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) != 0) {
    const int e = errno;
    close();
    throw std::runtime_error(std::string("setsockopt(SO_TIMESTAMPNS): ") + std::strerror(e));
  }
  const sockaddr_in a = resolve_ipv4(host, port);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    close();
    throw std::runtime_error("cannot bind UDP " + host + ":" + std::to_string(port) + ": " +
                             std::strerror(e));
  }
}

UdpSocket::~UdpSocket() { close(); }

void UdpSocket::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

int UdpSocket::local_port() const {
  sockaddr_in a{};
  socklen_t len = sizeof a;
  if (getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) return -1;
  return ntohs(a.sin_port);
}

UdpSocket::Rx UdpSocket::receive(std::span<std::uint8_t> buf, std::size_t& size, sockaddr_in& from,
                                 std::int64_t& receive_ns, std::int64_t timeout_ns) {
  for (;;) {
    iovec iov{buf.data(), buf.size()};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec))];
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_TRUNC);
    if (n >= 0) {
      receive_ns = 0;
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
          timespec t;
          std::memcpy(&t, CMSG_DATA(c), sizeof t);
          receive_ns = to_ns(t);
        }
      }
      if (receive_ns == 0) receive_ns = realtime_ns();
      // MSG_TRUNC returns the real length: an oversized datagram reports its size so the
      // decoder can count it as such.
      size = static_cast<std::size_t>(n);
      return Rx::kDatagram;
    }
    if (errno == EINTR) continue;
    // A datagram the kernel reports as refused (ICMP port unreachable from an earlier send) is
    // not a socket failure: the peer is not there yet.
    if (errno == ECONNREFUSED) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) return Rx::kError;
    if (timeout_ns <= 0) return Rx::kTimeout;
    pollfd p{fd_, POLLIN, 0};
    const timespec t = from_ns(timeout_ns);
    const std::int64_t start = monotonic_ns();
    const int rc = ::ppoll(&p, 1, &t, nullptr);
    if (rc == 0) return Rx::kTimeout;
    if (rc < 0 && errno != EINTR) return Rx::kError;
    timeout_ns -= monotonic_ns() - start;
  }
}

bool UdpSocket::send_to(std::span<const std::uint8_t> data, const sockaddr_in& to) {
  for (;;) {
    const ssize_t n = ::sendto(fd_, data.data(), data.size(), 0,
                               reinterpret_cast<const sockaddr*>(&to), sizeof to);
    if (n >= 0) return true;
    if (errno == EINTR) continue;
    return false;
  }
}

}  // namespace flexid::rig::detail
