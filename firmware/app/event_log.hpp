// Reading LCM event logs past damage. The format (LCM's eventlog): per event, big-endian,
//   int32 sync 0xEDA1DA01, int64 event number, int64 timestamp (us),
//   int32 channel length, int32 data length, channel bytes, data bytes.
// lcm's own reader stops at the first damaged event (and crashes on a data length of
// 0x7FFFFFFF); this one checks every header against the file (lengths in range, the event
// followed by the next sync word or by the end of the file), and past a damaged event
// scans for the next sync word whose event checks out, so one damaged event costs that
// event only. Every skipped region is recorded: offset, bytes, why.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace phomo {

struct LogRecord {
  std::int64_t eventnum = 0;
  std::int64_t timestamp = 0;  // us
  std::string channel;
  std::vector<std::uint8_t> data;
  std::int64_t offset = 0;  // byte offset of the event's sync word
};

struct LogDamage {
  std::int64_t offset = 0;   // first byte skipped
  std::int64_t skipped = 0;  // bytes skipped
  std::string what;          // why the event at `offset` was refused
};

inline constexpr std::uint32_t kLogSync = 0xEDA1DA01u;
inline constexpr int kLogMaxChannel = 1024;  // longer channel lengths are damage

class LogReader {
 public:
  explicit LogReader(const std::string& path);  // throws std::runtime_error naming the file
  LogReader(std::FILE* f, const std::string& name);  // takes a seekable stream (fmemopen: the fuzzer)
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;

  // The next readable event; false at the end of the file.
  bool next(LogRecord* ev);

  std::int64_t size() const { return size_; }
  std::int64_t offset() const { return pos_; }
  std::int64_t events() const { return events_; }
  const std::vector<LogDamage>& damage() const { return damage_; }
  std::int64_t skipped_bytes() const;
  const std::string& path() const { return path_; }

 private:
  struct Header {
    std::int64_t eventnum, timestamp;
    std::int32_t channel_len, data_len;
  };
  // Why the event at `at` cannot be read, or "" when it can (header filled).
  std::string check(std::int64_t at, Header* h, int depth);
  bool read_at(std::int64_t at, void* dst, std::size_t n);
  std::int64_t find_sync(std::int64_t from);  // offset of the next sync word, or size_

  std::FILE* f_ = nullptr;
  std::string path_;
  std::int64_t size_ = 0, pos_ = 0, events_ = 0;
  std::vector<LogDamage> damage_;
  std::vector<std::uint8_t> scan_;
};

}  // namespace phomo
