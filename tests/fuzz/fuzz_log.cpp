// libFuzzer target: arbitrary bytes as an LCM log, through the reader phomo-ctl --replay
// uses. It must never crash or hang, every event it returns must lie inside the input
// with the lengths it states, and the events plus the skipped bytes must account for
// every byte exactly once. Built by `make fuzz`.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "event_log.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> copy(data, data + size);
  std::FILE* f = size ? fmemopen(copy.data(), size, "rb") : std::tmpfile();
  if (!f) return 0;
  phomo::LogReader r(f, "fuzz");
  phomo::LogRecord ev;
  std::int64_t covered = 0, last_end = 0;
  while (r.next(&ev)) {
    const std::int64_t end = ev.offset + 28 + static_cast<std::int64_t>(ev.channel.size() + ev.data.size());
    if (ev.offset < last_end || end > static_cast<std::int64_t>(size)) std::abort();
    if (!ev.data.empty() && std::memcmp(data + ev.offset + 28 + ev.channel.size(), ev.data.data(), ev.data.size()) != 0)
      std::abort();
    covered += end - ev.offset;
    last_end = end;
  }
  if (covered + r.skipped_bytes() != static_cast<std::int64_t>(size)) std::abort();
  return 0;
}
