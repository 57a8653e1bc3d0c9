// The rig's live topics from rows as the loop's writer thread hands them over: rates, the
// status' counts against counts made here, and the messages' JSON against their schemas' keys.
#include "flexid/live/topics.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace flexid::live {
namespace {

struct RecordingSink : MessageSink {
  std::vector<Channel> channels;
  struct Message {
    std::uint32_t channel;
    std::uint64_t time_ns;
    nlohmann::json json;
  };
  std::vector<Message> messages;
  std::uint32_t add_channel(const Channel& c) override {
    channels.push_back(c);
    channels.back().id = static_cast<std::uint32_t>(channels.size());
    return channels.back().id;
  }
  void message(std::uint32_t channel, std::uint64_t time_ns, std::string_view json) override {
    messages.push_back({channel, time_ns, nlohmann::json::parse(json)});
  }
  std::vector<Message> on(const std::string& topic) const {
    std::vector<Message> out;
    for (const auto& m : messages) {
      if (channels.at(m.channel - 1).topic == topic) out.push_back(m);
    }
    return out;
  }
};

const std::vector<std::string> kColumns = {"time_s", "torque_cmd_Nm", "torque_Nm", "tip_m",
                                           "ctrl_latency_s"};

// 2 s at 1 kHz; every 100th sample is late (1.5 ms), the command is clamped for samples
// 500-509.
void feed(RigTopics& topics, int n = 2000) {
  topics.start(kColumns, 1e-3);
  for (int k = 0; k < n; ++k) {
    const double cmd = k >= 500 && k < 510 ? 2.0 : 0.1;
    const double row[] = {10.0 + k * 1e-3, cmd, std::min(cmd, 1.0), 1e-3 * k,
                          k % 100 == 99 ? 1.5e-3 : 50e-6};
    topics.sample(row, k < 1900 ? rig::Trip::kNone : rig::Trip::kStopRequested);
  }
}

TEST(RigTopics, PublishesSignalsAtTheRateLimitAndEverySampleWhenUnlimited) {
  RecordingSink limited;
  RigTopics a(limited, {.max_signal_rate_hz = 200.0});
  feed(a);
  const auto signals = limited.on("/rig/signals");
  EXPECT_EQ(signals.size(), 400u);  // 1 kHz / 5
  EXPECT_DOUBLE_EQ(signals[1].json["time_s"].get<double>(), 10.005);
  // Time stamps: the wall clock at start plus the time since the first sample.
  EXPECT_EQ(signals[1].time_ns - signals[0].time_ns, 5'000'000u);
  for (const auto& c : kColumns) EXPECT_TRUE(signals[0].json.contains(c)) << c;
  RecordingSink all;
  RigTopics b(all, {.max_signal_rate_hz = 0.0});
  feed(b);
  EXPECT_EQ(all.on("/rig/signals").size(), 2000u);
}

TEST(RigTopics, StatusCountsDeadlineMissesAndSaysWhenTheTorqueWasLimited) {
  RecordingSink sink;
  RigTopics topics(sink);
  feed(topics);
  const auto status = sink.on("/rig/status");
  ASSERT_EQ(status.size(), 10u);  // 5 Hz over 2 s
  // Status k is published at sample 200 k, after counting it: misses at samples 99, 199, ...
  EXPECT_EQ(status[3].json["deadline_misses"], 6);    // sample 600: 99..599
  EXPECT_EQ(status[3].json["torque_limited"], true);  // samples 500-509 were clamped
  EXPECT_EQ(status[4].json["torque_limited"], false);
  EXPECT_NEAR(status[4].json["max_latency_s"].get<double>(), 1.5e-3, 1e-12);
  EXPECT_EQ(status[0].json["state"], "running");
  EXPECT_EQ(topics.deadline_misses(), 20u);
  rig::RunReport report;
  report.stop_reason = "requested duration reached, ramping to zero";
  report.trip = rig::Trip::kStopRequested;
  topics.finish(report);
  const auto last = sink.on("/rig/status").back().json;
  EXPECT_EQ(last["state"], "stopped");
  EXPECT_EQ(last["stop_reason"], report.stop_reason);
  EXPECT_EQ(last["samples"], 2000);
}

TEST(RigTopics, SchemasNameEveryFieldTheMessagesCarry) {
  RecordingSink sink;
  RigTopics topics(sink);
  feed(topics, 10);
  ASSERT_EQ(sink.channels.size(), 3u);
  for (const Channel& c : sink.channels) {
    const auto schema = nlohmann::json::parse(c.schema);
    const auto msgs = sink.on(c.topic);
    for (const auto& m : msgs) {
      for (const auto& [key, value] : m.json.items()) {
        EXPECT_TRUE(schema["properties"].contains(key)) << c.topic << ": " << key;
      }
    }
  }
}

}  // namespace
}  // namespace flexid::live
