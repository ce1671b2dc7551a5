// libFuzzer target: arbitrary bytes on the image channel, through exactly the controller's
// per-frame path (plausibility check, decode, validation, conversion, servo step). It must
// never crash, and whatever it answers must be a finite twist, zero whenever it reports
// a fault. Built by `make fuzz` (clang, -fsanitize=fuzzer,address,undefined).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "config.hpp"
#include "controller.hpp"

using namespace phomo;

namespace {
constexpr int W = 64, H = 48;

Controller& controller() {
  static std::vector<std::uint8_t> desired = [] {
    std::vector<std::uint8_t> d(W * H);
    for (int i = 0; i < W * H; ++i) d[i] = static_cast<std::uint8_t>(128 + 100 * std::sin(0.3 * (i % W)) * std::cos(0.2 * (i / W)));
    return d;
  }();
  static Controller c = [] {
    ControllerConfig cfg = load_config("");
    return Controller(cfg, intrinsics_from_fovy(W, H, 45.0), ImageView{desired.data(), W, H, W, PixelType::u8});
  }();
  return c;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Controller& c = controller();
  static bot_core::image_t msg;
  static std::vector<bot_core::image_metadata_t> spare = [] {
    std::vector<bot_core::image_metadata_t> v;
    v.reserve(16);
    return v;
  }();
  static std::int64_t clock = 0;
  // the image time made newer than the last (bytes 8-15), so inputs are not all refused as
  // stale and the servo path stays covered; every other byte is the fuzzer's
  static std::vector<std::uint8_t> buf;
  buf.assign(data, data + size);
  ++clock;
  if (size >= 16 && size % 4 != 3)  // a quarter of the inputs keep their own time (stale frames covered)
    for (int i = 0; i < 8; ++i) buf[8 + i] = static_cast<std::uint8_t>((clock * 40000) >> (56 - 8 * i));
  const int len = static_cast<int>(size);
  if (decode_image_message(buf.data(), len, 8ll * W * H + 4096, &msg, &spare)) c.on_image(msg, clock * 1000, clock * 1000 + 1);
  else c.on_decode_error(clock * 1000);
  bool zero = true, finite = true;
  for (int i = 0; i < 3; ++i) {
    finite = finite && std::isfinite(c.twist.linear[i]) && std::isfinite(c.twist.angular[i]);
    zero = zero && c.twist.linear[i] == 0.0 && c.twist.angular[i] == 0.0;
  }
  // a fault's twist (status 100 + code) is zero; a stale frame leaves the last twist as it was
  if (!finite || (c.twist.status >= 100 && !zero)) std::abort();
  return 0;
}
