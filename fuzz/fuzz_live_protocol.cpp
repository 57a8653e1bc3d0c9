// libFuzzer target for the live view's client-request parser (live/protocol.hpp): every text
// message a browser or Foxglove client sends reaches it. Bad input must end in
// std::invalid_argument; what parses must respect the limits the server relies on (at most
// kMaxIdsPerRequest ids) and never be anything but subscribe, unsubscribe or refused.
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <stdexcept>
#include <string_view>

#include "flexid/live/protocol.hpp"

namespace fl = flexid::live;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;  // the server's read_message_max
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  fl::ClientRequest r;
  try {
    r = fl::parse_client_request(text);
  } catch (const std::invalid_argument&) {
    return 0;
  } catch (const std::exception&) {
    std::abort();  // anything else is a parser bug
  }
  switch (r.kind) {
    case fl::ClientRequest::Kind::kSubscribe:
      if (r.subscriptions.size() > fl::kMaxIdsPerRequest || r.op != "subscribe") std::abort();
      break;
    case fl::ClientRequest::Kind::kUnsubscribe:
      if (r.subscription_ids.size() > fl::kMaxIdsPerRequest || r.op != "unsubscribe") std::abort();
      break;
    case fl::ClientRequest::Kind::kRefused:
      if (!r.subscriptions.empty() || !r.subscription_ids.empty()) std::abort();
      break;
    default:
      std::abort();
  }
  return 0;
}
