// The ids phomo's publishers carry (an image source, a controller instance): random 64-bit
// numbers, never 0, printed and given as 16 hex digits. No LCM here: the configuration reads
// them too.
#pragma once

#include <cstdint>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>

namespace phomo {

// A random 64-bit id, never 0.
inline std::uint64_t random_source_id() {
  std::random_device rd;
  const std::uint64_t id = (std::uint64_t{rd()} << 32) ^ rd();
  return id != 0 ? id : 1;
}

// A source id as phomo's tools print it: 16 hex digits.
inline std::string source_id_hex(std::uint64_t id) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(id));
  return b;
}

// A source id as given (1-16 hex digits, not 0); false when it is not one.
inline bool parse_source_id(const std::string& s, std::uint64_t* id) {
  if (s.empty() || s.size() > 16) return false;
  std::size_t used = 0;
  try {
    *id = std::stoull(s, &used, 16);
  } catch (const std::exception&) {
    return false;
  }
  return used == s.size() && *id != 0;
}

}  // namespace phomo
