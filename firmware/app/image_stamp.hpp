// The stamps a phomo publisher puts on its image messages (bot_core.image_t keeps its
// fingerprint: they ride in its metadata), so that a consumer can tell streams apart:
//   "source": the publisher's id (random, never 0, fixed for its life; or given), 8 bytes
//   "seq":    its frame count, 8 bytes
//   "clock":  1 when utime is virtual (the lockstep simulator's time, which does not run at the
//             rate of any clock), absent otherwise: a receiver cannot judge such a frame's age
// all little-endian. phomo-ctl serves one source and holds on a second one (FAULT_SECOND_CAMERA).
#pragma once

#include <cstdint>
#include <vector>

#include "bot_core/image_t.hpp"
#include "source_id.hpp"

namespace phomo {

// A GRAY8 image message of W x H pixels (row-major, unpadded), no metadata: tests and benchmarks.
inline bot_core::image_t gray8_message(int W, int H, const std::vector<std::uint8_t>& pixels, std::int64_t utime) {
  bot_core::image_t m;
  m.utime = utime;
  m.width = W;
  m.height = H;
  m.row_stride = W;
  m.pixelformat = bot_core::image_t::PIXEL_FORMAT_GRAY;
  m.data = pixels;
  m.size = static_cast<std::int32_t>(pixels.size());
  m.nmetadata = 0;
  return m;
}

// Sets the stamps (the metadata's first entries; buffers reused frame to frame).
inline void stamp_image(bot_core::image_t* m, std::uint64_t source, std::int64_t seq, bool virtual_clock = false) {
  static const char* const keys[3] = {"source", "seq", "clock"};
  const std::uint64_t values[3] = {source, static_cast<std::uint64_t>(seq), 1};
  const std::size_t n = virtual_clock ? 3 : 2;
  if (m->metadata.size() != n) m->metadata.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    bot_core::image_metadata_t& md = m->metadata[k];
    if (md.key != keys[k]) md.key = keys[k];
    md.n = 8;
    if (md.value.size() != 8) md.value.resize(8);
    for (int i = 0; i < 8; ++i) md.value[i] = static_cast<std::uint8_t>(values[k] >> (8 * i));
  }
  m->nmetadata = static_cast<std::int32_t>(n);
}

}  // namespace phomo
