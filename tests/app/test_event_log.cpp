// The log reader against logs written by lcm's own writer, then damaged byte by byte the
// way disks and killed loggers damage them: every event outside the damage is read back.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <iterator>
#include <lcm/lcm-cpp.hpp>
#include <string>
#include <vector>

#include "event_log.hpp"

using phomo::LogReader;
using phomo::LogRecord;

namespace {

struct Written {
  std::vector<std::int64_t> offsets;  // of each event's sync word
  std::vector<std::vector<std::uint8_t>> payloads;
};

std::string tmp(const std::string& name) { return ::testing::TempDir() + "phomo_" + std::to_string(getpid()) + "_" + name; }

// n events on two channels; payloads of varied length, some carrying the sync word itself
Written write_log(const std::string& path, int n) {
  Written w;
  {
    lcm::LogFile f(path, "w");
    for (int i = 0; i < n; ++i) {
      std::vector<std::uint8_t> d(static_cast<std::size_t>(100 + 37 * (i % 11)));
      for (std::size_t k = 0; k < d.size(); ++k) d[k] = static_cast<std::uint8_t>(i * 7 + k * 13);
      if (i % 3 == 0) {  // a sync word inside the data must not be taken for an event
        const std::uint8_t s[4] = {0xED, 0xA1, 0xDA, 0x01};
        std::memcpy(d.data() + 10, s, 4);
      }
      lcm::LogEvent ev{};
      ev.timestamp = 1000 * i;
      ev.channel = i % 2 ? "PHOMO_TWIST" : "PHOMO_IMAGE";  // both 11 bytes
      ev.datalen = static_cast<std::int32_t>(d.size());
      ev.data = d.data();
      f.writeEvent(&ev);
      w.payloads.push_back(d);
    }
  }
  // the writer's layout: offsets follow from the lengths
  std::int64_t at = 0;
  for (int i = 0; i < n; ++i) {
    w.offsets.push_back(at);
    at += 28 + 11 + static_cast<std::int64_t>(w.payloads[i].size());
  }
  return w;
}

std::vector<std::uint8_t> slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}
void spit(const std::string& p, const std::vector<std::uint8_t>& b) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}
void put_be32(std::vector<std::uint8_t>& b, std::int64_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[static_cast<std::size_t>(at + i)] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}

std::vector<LogRecord> read_all(LogReader& r) {
  std::vector<LogRecord> out;
  LogRecord ev;
  while (r.next(&ev)) out.push_back(ev);
  return out;
}

// every event but those in `lost` is read, in order, with its data
void expect_all_but(const std::vector<LogRecord>& got, const Written& w, const std::vector<int>& lost) {
  std::vector<int> want;
  for (int i = 0; i < static_cast<int>(w.payloads.size()); ++i)
    if (std::find(lost.begin(), lost.end(), i) == lost.end()) want.push_back(i);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < want.size(); ++k) {
    EXPECT_EQ(got[k].timestamp, 1000 * want[k]);
    EXPECT_EQ(got[k].offset, w.offsets[static_cast<std::size_t>(want[k])]);
    EXPECT_EQ(got[k].data, w.payloads[static_cast<std::size_t>(want[k])]);
  }
}

}  // namespace

TEST(EventLog, ReadsAnUndamagedLogWhole) {
  const std::string p = tmp("whole.lcmlog");
  const Written w = write_log(p, 40);
  LogReader r(p);
  expect_all_but(read_all(r), w, {});
  EXPECT_TRUE(r.damage().empty());
  EXPECT_EQ(r.skipped_bytes(), 0);
}

// One length field (data at byte 24 of the header, channel at 20) of event k set to len:
// that event is lost, every other one read, one damaged region of exactly its bytes.
void expect_one_event_lost(int field, std::uint32_t len, int k) {
  const std::string p = tmp("one.lcmlog");
  const Written w = write_log(p, 30);
  auto b = slurp(p);
  put_be32(b, w.offsets[static_cast<std::size_t>(k)] + field, len);
  spit(p, b);
  LogReader r(p);
  expect_all_but(read_all(r), w, {k});
  ASSERT_EQ(r.damage().size(), 1u) << len;
  EXPECT_EQ(r.damage()[0].offset, w.offsets[static_cast<std::size_t>(k)]);
  EXPECT_EQ(r.damage()[0].skipped, w.offsets[static_cast<std::size_t>(k) + 1] - w.offsets[static_cast<std::size_t>(k)]);
}

// The length that crashed lcm's reader (issue 12), and its neighbours: the event is lost,
// the next ones are not.
TEST(EventLog, HugeDataLengthCostsOneEvent) {
  for (std::uint32_t len : {0x7FFFFFFFu, 0x7FFFFFFEu, 0x40000000u, 0x80000000u, 0xFFFFFFFFu, 5u})
    expect_one_event_lost(24, len, 12);
}

TEST(EventLog, BadChannelLengthsAndNamesCostOneEvent) {
  for (std::uint32_t len : {0u, 0x7FFFFFFFu, 0xFFFFFFFFu, 3u}) expect_one_event_lost(20, len, 5);
  const std::string p = tmp("name.lcmlog");
  const Written w = write_log(p, 30);
  auto b = slurp(p);
  b[static_cast<std::size_t>(w.offsets[7] + 28)] = 0;  // a NUL in the channel name
  spit(p, b);
  LogReader r(p);
  expect_all_but(read_all(r), w, {7});
}

TEST(EventLog, CorruptSyncWordCostsThatEventOnly) {
  const std::string p = tmp("sync.lcmlog");
  const Written w = write_log(p, 30);
  auto b = slurp(p);
  b[static_cast<std::size_t>(w.offsets[20])] ^= 0xFF;  // event 19 before it is whole
  spit(p, b);
  LogReader r(p);
  expect_all_but(read_all(r), w, {20});
  ASSERT_EQ(r.damage().size(), 1u);
  EXPECT_EQ(r.damage()[0].offset, w.offsets[20]);
  EXPECT_EQ(r.damage()[0].skipped, w.offsets[21] - w.offsets[20]);
}

// A block overwritten across three events (with a false sync word in it): those three
// are lost, the rest read.
TEST(EventLog, OverwrittenBlockCostsTheEventsItTouches) {
  const std::string p = tmp("block.lcmlog");
  const Written w = write_log(p, 30);
  auto b = slurp(p);
  const std::int64_t from = w.offsets[10] + 5, to = w.offsets[12] + 3;
  for (std::int64_t i = from; i < to; ++i) b[static_cast<std::size_t>(i)] = 0x5A;
  put_be32(b, from + 100, phomo::kLogSync);
  spit(p, b);
  LogReader r(p);
  expect_all_but(read_all(r), w, {10, 11, 12});
  EXPECT_EQ(r.skipped_bytes(), w.offsets[13] - w.offsets[10]);
}

TEST(EventLog, TornTailIsReportedAndEverythingBeforeIsRead) {
  for (int cut : {1, 10, 27, 40, 200}) {
    const std::string p = tmp("torn.lcmlog");
    const Written w = write_log(p, 20);
    auto b = slurp(p);
    b.resize(static_cast<std::size_t>(w.offsets[19] + cut));
    spit(p, b);
    LogReader r(p);
    expect_all_but(read_all(r), w, {19});
    ASSERT_EQ(r.damage().size(), 1u);
    EXPECT_EQ(r.damage()[0].skipped, cut);
  }
}

TEST(EventLog, RandomBytesAreAllDamageAndNoCrash) {
  const std::string p = tmp("random.lcmlog");
  std::vector<std::uint8_t> b(200000);
  std::uint32_t x = 12345;
  for (auto& v : b) v = static_cast<std::uint8_t>((x = x * 1664525u + 1013904223u) >> 24);
  spit(p, b);
  LogReader r(p);
  EXPECT_TRUE(read_all(r).empty());
  EXPECT_EQ(r.skipped_bytes(), 200000);
  spit(p, {});
  LogReader e(p);
  EXPECT_TRUE(read_all(e).empty());
  EXPECT_TRUE(e.damage().empty());
}

TEST(EventLog, MissingFileNamesItself) {
  try {
    LogReader r("/nonexistent/phomo.lcmlog");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/phomo.lcmlog"), std::string::npos);
  }
}

// Random bytes in the sync word or a length field of random events (adjacent ones
// included): exactly those events are lost (the Python reader's test does the same).
// Known limit: when one header loses both its sync word and a length, nothing tells
// whether the event before it ends there, and that event is refused as well.
TEST(EventLog, RandomHeaderDamageCostsExactlyTheDamagedEvents) {
  std::uint32_t x = 99;
  auto rnd = [&x]() { return (x = x * 1664525u + 1013904223u); };
  for (int trial = 0; trial < 50; ++trial) {
    const std::string p = tmp("rand.lcmlog");
    const Written w = write_log(p, 30);
    auto b = slurp(p);
    std::vector<int> hit;
    for (int k = 0; k < 5; ++k) {
      const int e = static_cast<int>(rnd() % 30);
      if (std::find(hit.begin(), hit.end(), e) != hit.end()) continue;  // one field an event (see below)
      hit.push_back(e);
      const int field = std::array<int, 3>{0, 20, 24}[rnd() % 3];
      put_be32(b, w.offsets[static_cast<std::size_t>(e)] + field, rnd());
    }
    spit(p, b);
    LogReader r(p);
    SCOPED_TRACE(trial);
    expect_all_but(read_all(r), w, hit);
  }
}
