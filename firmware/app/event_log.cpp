#include "event_log.hpp"

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace phomo {

namespace {

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}
std::uint64_t be64(const std::uint8_t* p) { return (std::uint64_t{be32(p)} << 32) | be32(p + 4); }

constexpr std::int64_t kHeader = 4 + 8 + 8 + 4 + 4;
constexpr int kMaxChain = 4;  // successive events whose sync word alone is damaged, looked through

}  // namespace

LogReader::LogReader(const std::string& path) : path_(path) {
  f_ = std::fopen(path.c_str(), "rb");
  if (!f_) throw std::runtime_error(path + ": cannot open (" + std::strerror(errno) + ")");
  if (fseeko(f_, 0, SEEK_END) != 0 || (size_ = ftello(f_)) < 0) {
    std::fclose(f_);
    throw std::runtime_error(path + ": not a seekable file");
  }
  scan_.resize(1 << 16);
}

LogReader::LogReader(std::FILE* f, const std::string& name) : f_(f), path_(name) {
  if (!f_ || fseeko(f_, 0, SEEK_END) != 0 || (size_ = ftello(f_)) < 0) {
    if (f_) std::fclose(f_);
    f_ = nullptr;
    throw std::runtime_error(name + ": not a seekable stream");
  }
  scan_.resize(1 << 16);
}

LogReader::~LogReader() {
  if (f_) std::fclose(f_);
}

std::int64_t LogReader::skipped_bytes() const {
  std::int64_t n = 0;
  for (const auto& d : damage_) n += d.skipped;
  return n;
}

bool LogReader::read_at(std::int64_t at, void* dst, std::size_t n) {
  if (at < 0 || at + static_cast<std::int64_t>(n) > size_) return false;
  if (fseeko(f_, at, SEEK_SET) != 0) return false;
  return std::fread(dst, 1, n, f_) == n;
}

// An event's lengths are trusted when they lead to the end of the file, to the next
// event's sync word (or, in a torn tail, to a prefix of one), or to a header whose own
// sync word is damaged but whose lengths lead on in turn (up to four in a row): then the damage is the next
// event's, not this one's.
std::string LogReader::check(std::int64_t at, Header* h, int depth) {
  const std::int64_t left = size_ - at;
  std::uint8_t b[kHeader];
  if (left < kHeader) return "truncated header (" + std::to_string(left) + " bytes left)";
  if (!read_at(at, b, sizeof b)) return "read error";
  if (depth == 0 && be32(b) != kLogSync) return "no sync word";
  h->eventnum = static_cast<std::int64_t>(be64(b + 4));
  h->timestamp = static_cast<std::int64_t>(be64(b + 12));
  h->channel_len = static_cast<std::int32_t>(be32(b + 20));
  h->data_len = static_cast<std::int32_t>(be32(b + 24));
  if (h->channel_len <= 0 || h->channel_len > kLogMaxChannel)
    return "channel length " + std::to_string(h->channel_len) + " out of range";
  if (h->data_len < 0) return "data length " + std::to_string(h->data_len) + " negative";
  const std::int64_t end = at + kHeader + h->channel_len + std::int64_t{h->data_len};
  if (end > size_)
    return "event of " + std::to_string(end - at) + " bytes runs past the end (" + std::to_string(left) + " bytes left)";
  char ch[kLogMaxChannel];
  if (!read_at(at + kHeader, ch, static_cast<std::size_t>(h->channel_len))) return "read error";
  for (int i = 0; i < h->channel_len; ++i)
    if (static_cast<unsigned char>(ch[i]) < 0x20 || static_cast<unsigned char>(ch[i]) == 0x7f)
      return "channel name not printable";
  if (end == size_) return "";
  const std::uint8_t pat[4] = {0xED, 0xA1, 0xDA, 0x01};
  std::uint8_t s[4];
  const std::size_t n = static_cast<std::size_t>(std::min<std::int64_t>(4, size_ - end));
  if (read_at(end, s, n) && std::memcmp(s, pat, n) == 0) return "";
  Header g{};
  if (depth < kMaxChain && check(end, &g, depth + 1).empty()) return "";
  return "lengths do not lead to the next event";
}

std::int64_t LogReader::find_sync(std::int64_t from) {
  const std::uint8_t pat[4] = {0xED, 0xA1, 0xDA, 0x01};
  while (from + 4 <= size_) {
    const std::int64_t n = std::min<std::int64_t>(static_cast<std::int64_t>(scan_.size()), size_ - from);
    if (!read_at(from, scan_.data(), static_cast<std::size_t>(n))) return size_;
    for (std::int64_t i = 0; i + 4 <= n; ++i)
      if (scan_[i] == pat[0] && std::memcmp(&scan_[i], pat, 4) == 0) return from + i;
    from += n - 3;  // a sync word across the chunk boundary is found by the next chunk
  }
  return size_;
}

bool LogReader::next(LogRecord* ev) {
  while (pos_ < size_) {
    Header h{};
    std::string why = check(pos_, &h, 0);
    if (why.empty()) {
      ev->offset = pos_;
      ev->eventnum = h.eventnum;
      ev->timestamp = h.timestamp;
      ev->channel.resize(static_cast<std::size_t>(h.channel_len));
      ev->data.resize(static_cast<std::size_t>(h.data_len));
      if (read_at(pos_ + kHeader, ev->channel.data(), ev->channel.size()) &&
          (h.data_len == 0 || read_at(pos_ + kHeader + h.channel_len, ev->data.data(), ev->data.size()))) {
        pos_ += kHeader + h.channel_len + h.data_len;
        ++events_;
        return true;
      }
      why = "read error";
    }
    // damaged: the next sync word whose event checks out
    const std::int64_t from = pos_;
    std::int64_t at = find_sync(pos_ + 1);
    while (at < size_) {
      Header g{};
      if (check(at, &g, 0).empty()) break;
      at = find_sync(at + 1);
    }
    damage_.push_back({from, at - from, why});
    pos_ = at;
  }
  return false;
}

}  // namespace phomo
