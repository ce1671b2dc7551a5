#include "controller.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace phomo {

using bot_core::image_t;
using S = phomo::status_t;

const char* fault_name(std::int32_t f) {
  switch (f) {
    case S::FAULT_NONE: return "none";
    case S::FAULT_WATCHDOG: return "watchdog";
    case S::FAULT_DECODE: return "decode";
    case S::FAULT_PIXEL_FORMAT: return "pixel_format";
    case S::FAULT_SIZE: return "size";
    case S::FAULT_LAYOUT: return "layout";
    case S::FAULT_NON_FINITE: return "non_finite";
    case S::FAULT_ILL_CONDITIONED: return "ill_conditioned";
    case S::FAULT_DEADLINE: return "deadline";
    case S::FAULT_EXPOSURE: return "exposure";
    case S::FAULT_FALLBACK_DESIRED: return "fallback_desired";
    case S::FAULT_DAMPED: return "damped";
    case S::FAULT_STALE_FRAME: return "stale_frame";
    case S::FAULT_NO_STRUCTURE: return "no_structure";
    case S::FAULT_FOREIGN_PUBLISHER: return "foreign_publisher";
    case S::FAULT_NOT_ALIGNED: return "not_aligned";
    case S::FAULT_SECOND_CAMERA: return "second_camera";
    case S::FAULT_OLD_FRAME: return "old_frame";
    case S::FAULT_GOAL_MISMATCH: return "goal_mismatch";
    case S::FAULT_ACQUIRING: return "acquiring";
    case S::FAULT_AMBIGUOUS_GOAL: return "ambiguous_goal";
  }
  return "?";
}

Controller::Controller(const ControllerConfig& config, const Intrinsics& camera, const ImageView& desired,
                       const RemapModel& undistort, Acquirer::Run acquisition)
    : config_(config), camera_(camera), undistort_(undistort) {
  if (!undistort_.empty() && (undistort_.width != camera.width || undistort_.height != camera.height))
    throw std::invalid_argument("undistortion maps of another size than the camera");
  if (!undistort_.empty()) undistorted_ = make_remap_data(undistort_);
  ServoConfig sc = config.servo;
  if (sc.weight.kind != WeightKind::none && sc.weight.a == 0.0)
    sc.weight.a = weight_a_for_border(sc.weight.kind, sc.weight.K, config.border, camera.r_border());
  // The taught image must be one a frame could be served on, by the same measures: exposure
  // and structure (a uniform grey, a white or a noise image), before anything is built on it ...
  if (const std::int32_t e = exposure_fault(desired); e != S::FAULT_NONE)
    throw std::invalid_argument(std::string("the taught image is not fit to servo on: ") + fault_name(e) +
                                (e == S::FAULT_EXPOSURE ? " (flat, black or saturated)"
                                                        : " (no spatial structure: neighbouring pixels as unlike as any two)"));
  model_ = make_servo_model(camera, sc, desired);
  data_ = make_servo_data(model_);
  // ... and for the homography its own alignment verified (enough texture in enough cells to
  // tell a right fit from a wrong one).
  if (uses_alignment(model_.config.method)) {
    HomographyData self = make_homography_data(model_.homography);
    self.valid = true;  // warm from the identity: the taught image against itself
    HomographyResult r;
    align_homography(model_.homography, self, desired, &r);
    if (!r.ok)
      throw std::invalid_argument("the taught image is not fit to servo on: its own alignment does not verify (" +
                                  std::to_string(r.cells_agreeing) + " of " + std::to_string(r.cells_textured) +
                                  " textured cells agree; too little texture for homography.verify_texture " +
                                  std::to_string(model_.config.homography.verify_texture) + ")");
    // ... and unique: a taught view that matches itself elsewhere (a periodic target a period
    // off) makes a rest there look like the goal; such a goal is never claimed CONVERGED
    self_match_ = mark_self_match(model_.homography, desired);
    // a tracked frame on the frame path is the near start alone; its run from the top, when
    // the near start does not verify, goes beside it like a search
    data_.homography.stage = TrackStage::near;
    acquirer_ = std::make_unique<Acquirer>(model_.homography, &data_.homography, acquisition);
  }
  gray8_.assign(static_cast<std::size_t>(camera.width) * camera.height, 0);
  gray16_.assign(static_cast<std::size_t>(camera.width) * camera.height, 0);
  twist.frame_id = "camera";
  twist.instance = flange_twist.instance = 1;
  flange_twist.frame_id = "flange";
  if (config.has_hand_eye) {
    Vector6d he;
    for (int i = 0; i < 6; ++i) he[i] = config.hand_eye[i];
    eMc_ = pose_from_vector(he);
  }
  status.method = method_name(sc.method);
  status.nfeatures = static_cast<std::int8_t>(model_.config.method == Method::homography ? 6
                                              : model_.config.method == Method::patch ? (model_.config.dof == 4 ? 4 : 6)
                                                                                      : model_.moments.features.size());
  status.deadline_us = static_cast<float>(config.deadline_ms * 1e3);
  status.mode = S::MODE_HOLD;
  // s*: the taught image's moment features (for patch the taught patch's), or for homography
  // the goal pose itself (0)
  for (int i = 0; i < 6; ++i) status.desired[i] = model_.config.method == Method::homography ? 0.0 : model_.s_star[i];
}

namespace {
// One twist message, camera or flange: the same fields from the same command.
void set_twist(phomo::twist_t& t, const Vector6d& v, std::int32_t code, std::int64_t now_us, std::int64_t image_utime,
               std::int64_t image_seq, std::int64_t seq) {
  t.utime = now_us;
  t.image_utime = image_utime;
  t.image_seq = image_seq;
  for (int i = 0; i < 3; ++i) {
    t.linear[i] = v[i];
    t.angular[i] = v[3 + i];
  }
  t.status = code;
  t.seq = seq;
}

Vector6d twist_vector(const phomo::twist_t& t) {
  Vector6d v;
  for (int i = 0; i < 3; ++i) {
    v[i] = t.linear[i];
    v[3 + i] = t.angular[i];
  }
  return v;
}
}  // namespace

void Controller::fill_twist(const Vector6d& v, std::int32_t code, std::int64_t now_us, std::int64_t image_utime,
                            std::int64_t seq) {
  const std::int64_t n = next_seq_++;  // every twist filled is published once
  set_twist(twist, v, code, now_us, image_utime, seq, n);
  // with a hand-eye transform, the same motion as the flange's twist, in the flange frame
  if (config_.has_hand_eye) set_twist(flange_twist, twist_in_frame(eMc_, v), code, now_us, image_utime, seq, n);
  data_.plane_est.twist_prev = v;  // the motion the plane estimate's next update answers
  status.utime = now_us;
  status.image_utime = image_utime;
  status.image_seq = seq;
  status.allocations = allocations;
  if (acquirer_) status.acquisitions = acquirer_->searches();
}

void Controller::hold(std::int32_t code) {
  status.mode = S::MODE_HOLD;
  status.fault = code;
  judge_.reset();
  data_.plane_est.have_prev = false;  // the next frame's change is not one twist's
}

void Controller::fault(std::int32_t code, std::int64_t now_us, std::int64_t image_utime, std::int64_t seq) {
  hold(code);
  fill_twist(Vector6d::Zero(), twist_fault(code), now_us, image_utime, seq);
}

int image_layout(const image_t& msg, std::int32_t* code) {
  int bpp = 0;
  switch (msg.pixelformat) {
    case image_t::PIXEL_FORMAT_GRAY: bpp = 1; break;
    case image_t::PIXEL_FORMAT_RGB:
    case image_t::PIXEL_FORMAT_BGR: bpp = 3; break;
    case image_t::PIXEL_FORMAT_RGBA:
    case image_t::PIXEL_FORMAT_BGRA: bpp = 4; break;
    case image_t::PIXEL_FORMAT_LE_GRAY16:
    case image_t::PIXEL_FORMAT_BE_GRAY16: bpp = 2; break;
    default: *code = S::FAULT_PIXEL_FORMAT; return 0;
  }
  if (msg.width <= 0 || msg.height <= 0) {
    *code = S::FAULT_SIZE;
    return 0;
  }
  const std::int64_t row = static_cast<std::int64_t>(msg.width) * bpp;
  const std::int64_t need = static_cast<std::int64_t>(msg.row_stride) * (msg.height - 1) + row;
  if (msg.row_stride < row || msg.size < need || msg.size != static_cast<std::int64_t>(msg.data.size())) {
    *code = S::FAULT_LAYOUT;
    return 0;
  }
  return bpp;
}

bool image_view_of(const image_t& msg, const Intrinsics& camera_, std::vector<std::uint8_t>& gray8_,
                   std::vector<std::uint16_t>& gray16_, ImageView* view, std::int32_t* code) {
  const int W = camera_.width, H = camera_.height;
  std::int32_t layout_code = S::FAULT_NONE;
  const int bpp = image_layout(msg, &layout_code);
  if (layout_code == S::FAULT_PIXEL_FORMAT) {  // the order of the checks: format, size, layout
    *code = layout_code;
    return false;
  }
  if (msg.width != W || msg.height != H) {
    *code = S::FAULT_SIZE;
    return false;
  }
  if (bpp == 0) {
    *code = layout_code;
    return false;
  }
  const std::uint8_t* base = msg.data.data();
  switch (msg.pixelformat) {
    case image_t::PIXEL_FORMAT_GRAY:
      *view = ImageView{base, W, H, static_cast<std::size_t>(msg.row_stride), PixelType::u8};
      return true;
    case image_t::PIXEL_FORMAT_LE_GRAY16:
      if (msg.row_stride % 2 == 0) {
        *view = ImageView{base, W, H, static_cast<std::size_t>(msg.row_stride), PixelType::u16};
        return true;
      }
      [[fallthrough]];
    case image_t::PIXEL_FORMAT_BE_GRAY16: {
      const bool big = msg.pixelformat == image_t::PIXEL_FORMAT_BE_GRAY16;
      for (int v = 0; v < H; ++v) {
        const std::uint8_t* r = base + static_cast<std::size_t>(v) * msg.row_stride;
        std::uint16_t* o = gray16_.data() + static_cast<std::size_t>(v) * W;
        for (int u = 0; u < W; ++u)
          o[u] = big ? static_cast<std::uint16_t>(r[2 * u] << 8 | r[2 * u + 1])
                     : static_cast<std::uint16_t>(r[2 * u + 1] << 8 | r[2 * u]);
      }
      *view = ImageView{reinterpret_cast<const std::uint8_t*>(gray16_.data()), W, H, W * sizeof(std::uint16_t), PixelType::u16};
      return true;
    }
    default: {
      // colour: BT.601 luma in integers (the weights OpenCV uses), R, G, B located by format
      const bool bgr = msg.pixelformat == image_t::PIXEL_FORMAT_BGR || msg.pixelformat == image_t::PIXEL_FORMAT_BGRA;
      const int ri = bgr ? 2 : 0, bi = bgr ? 0 : 2;
      for (int v = 0; v < H; ++v) {
        const std::uint8_t* r = base + static_cast<std::size_t>(v) * msg.row_stride;
        std::uint8_t* o = gray8_.data() + static_cast<std::size_t>(v) * W;
        for (int u = 0; u < W; ++u) {
          const std::uint8_t* p = r + u * bpp;
          o[u] = static_cast<std::uint8_t>((299 * p[ri] + 587 * p[1] + 114 * p[bi] + 500) / 1000);
        }
      }
      *view = ImageView{gray8_.data(), W, H, static_cast<std::size_t>(W), PixelType::u8};
      return true;
    }
  }
}

bool image_message_plausible(const std::uint8_t* buf, int len, std::int64_t max_data, std::int32_t* nmetadata) {
  auto be32 = [&](int off) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(buf[off]) << 24 | static_cast<std::uint32_t>(buf[off + 1]) << 16 |
                                     static_cast<std::uint32_t>(buf[off + 2]) << 8 | buf[off + 3]);
  };
  // fingerprint 8, utime 8, width height row_stride pixelformat size 4 each, data, nmetadata 4
  constexpr int kFixed = 8 + 8 + 5 * 4;
  if (!buf || len < kFixed + 4) return false;
  std::uint64_t hash = 0;
  for (int i = 0; i < 8; ++i) hash = hash << 8 | buf[i];
  if (hash != static_cast<std::uint64_t>(image_t::getHash())) return false;
  const std::int32_t size = be32(32);
  if (size < 0 || size > max_data || size > len - kFixed - 4) return false;
  const std::int32_t nmeta = be32(kFixed + size);
  // each entry: a string (4-byte length incl. its NUL, bytes), a 4-byte count, bytes
  if (nmeta < 0 || nmeta > (len - kFixed - 4 - size) / 9) return false;
  std::int64_t pos = kFixed + size + 4;
  for (std::int32_t i = 0; i < nmeta; ++i) {
    if (pos + 4 > len) return false;
    const std::int32_t slen = be32(static_cast<int>(pos));
    if (slen < 1 || slen > len - pos - 4) return false;
    pos += 4 + slen;
    if (pos + 4 > len) return false;
    const std::int32_t n = be32(static_cast<int>(pos));
    if (n < 0 || n > len - pos - 4) return false;
    pos += 4 + n;
  }
  if (nmetadata) *nmetadata = nmeta;
  return pos <= len;
}

bool decode_image_message(const std::uint8_t* buf, int len, std::int64_t max_data, image_t* msg,
                          std::vector<bot_core::image_metadata_t>* spare) {
  std::int32_t nmeta = 0;
  if (!image_message_plausible(buf, len, max_data, &nmeta)) return false;
  if (spare) {  // the decoder's resize(nmeta) then neither frees nor constructs an entry
    auto& md = msg->metadata;
    while (static_cast<std::int32_t>(md.size()) > nmeta && spare->size() < spare->capacity()) {
      spare->push_back(std::move(md.back()));
      md.pop_back();
    }
    while (static_cast<std::int32_t>(md.size()) < nmeta && !spare->empty() && md.size() < md.capacity()) {
      md.push_back(std::move(spare->back()));
      spare->pop_back();
    }
  }
  try {
    return msg->decode(buf, 0, len) >= 0;
  } catch (const std::exception&) {
    return false;
  }
}

// Exposure check on a fixed 1-in-8 grid of pixels (fixed work per frame): a flat image
// (black, saturated or uniform: intensity range under 4 % of full scale) or one that is
// more than 90 % saturated carries nothing to servo on; the moments of a saturated image
// are finite (those of the weight alone) and would command a motion. A target on black
// is fine: black is the background plain moments want. Structure: on the same grid, the
// mean difference between a pixel and its right and lower neighbours against the mean
// deviation from the grid's mean. Independent noise gives 2/sqrt(pi) / sqrt(2/pi) = 1.41
// (Gaussian; 1.33 uniform); optics blur neighbours together, and every scene rendered or
// photographed for the tests stays under 0.6: above 1.0 the frame is noise.
std::int32_t exposure_fault(const ImageView& v) {
  const double full = v.type == PixelType::u16 ? 65535.0 : 255.0;
  double lo = full, hi = 0, sum = 0, diff = 0;
  int n = 0, saturated = 0, nd = 0;
  for (int y = 4; y < v.height; y += 8)
    for (int x = 4; x < v.width; x += 8) {
      const double p = v.at(x, y);
      lo = std::min(lo, p);
      hi = std::max(hi, p);
      saturated += p >= full * 254.0 / 255.0;
      sum += p;
      ++n;
      if (x + 1 < v.width && y + 1 < v.height) {
        diff += std::abs(p - v.at(x + 1, y)) + std::abs(p - v.at(x, y + 1));
        nd += 2;
      }
    }
  if (n == 0 || hi - lo < 0.04 * full || saturated > n * 9 / 10) return S::FAULT_EXPOSURE;
  const double mean = sum / n;
  double dev = 0;
  for (int y = 4; y < v.height; y += 8)
    for (int x = 4; x < v.width; x += 8) dev += std::abs(v.at(x, y) - mean);
  dev /= n;
  if (nd > 0 && diff / nd > 1.0 * dev) return S::FAULT_NO_STRUCTURE;
  return S::FAULT_NONE;
}

void Controller::on_image(const image_t& msg, std::int64_t arrival_us, std::int64_t decoded_us) {
  std::int64_t seq = -1, source = 0;
  bool virtual_clock = false;
  for (const auto& md : msg.metadata) {
    if (md.n != 8 || md.value.size() < 8) continue;
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(md.value[i]) << (8 * i);
    if (md.key == "seq") seq = static_cast<std::int64_t>(v);
    if (md.key == "source") source = static_cast<std::int64_t>(v);
    if (md.key == "clock") virtual_clock = v == 1;
  }
  status.decode_us = static_cast<float>(decoded_us - arrival_us);
  twist_due = true;
  excess_us_ = 0;
  // Another controller publishes on this one's output: neither may drive the robot.
  if (last_foreign_us_ >= 0 && arrival_us - last_foreign_us_ < kForeignQuietUs) {
    fault(S::FAULT_FOREIGN_PUBLISHER, decoded_us, msg.utime, seq);
    return;
  }
  // One camera: the source named in the configuration, or the first heard (again once it has
  // been silent for kStreamRestartUs: a restarted camera draws a new id). A frame of another
  // source (or one without an id beside one with) is a second camera: its frames and the
  // served stream's are answered with zero twists until the served one alone was heard for
  // kForeignQuietUs.
  if (config_.image_source != 0) {
    source_locked_ = true;
    status.image_source = static_cast<std::int64_t>(config_.image_source);
  } else if (!source_locked_ || arrival_us - last_own_us_ > kStreamRestartUs) {
    source_locked_ = true;
    status.image_source = source;
  }
  if (source != status.image_source) {
    ++status.foreign_images;
    last_foreign_image_us_ = arrival_us;
    fault(S::FAULT_SECOND_CAMERA, decoded_us, msg.utime, seq);
    return;
  }
  last_own_us_ = arrival_us;
  if (last_foreign_image_us_ >= 0 && arrival_us - last_foreign_image_us_ < kForeignQuietUs) {
    fault(S::FAULT_SECOND_CAMERA, decoded_us, msg.utime, seq);
    return;
  }
  // A run of deadline misses holds a zero twist until a frame is on time again.
  if (status.misses_in_row >= config_.max_misses) {
    fault(S::FAULT_DEADLINE, decoded_us, msg.utime, seq);
    return;
  }
  ImageView view;
  std::int32_t code = S::FAULT_NONE;
  if (!image_view_of(msg, camera_, gray8_, gray16_, &view, &code)) {
    ++status.images_rejected;
    fault(code, decoded_us, msg.utime, seq);
    return;
  }
  // lens distortion: the pinhole image (same size, same K) from maps built at start
  if (!undistort_.empty() && !remap(undistort_, undistorted_, view, &view)) {
    ++status.images_rejected;
    fault(S::FAULT_LAYOUT, decoded_us, msg.utime, seq);
    return;
  }
  if (const std::int32_t e = exposure_fault(view); e != S::FAULT_NONE) {
    ++status.images_rejected;
    fault(e, decoded_us, msg.utime, seq);
    return;
  }
  // A frame not newer than the last one served (a duplicate, or out of order) is stale: it
  // is not answered (the twist of the newer frame stands; the watchdog bounds it). A jump
  // back by more than kStreamRestartUs is a restarted camera stream, served afresh.
  if (last_frame_utime_ != 0 && msg.utime <= last_frame_utime_) {
    // in 128 bits: any two int64 times (fuzzing found the overflow at -2^63)
    if (static_cast<__int128>(last_frame_utime_) - msg.utime < kStreamRestartUs) {
      twist_due = false;
      ++status.images_rejected;
      status.fault = S::FAULT_STALE_FRAME;
      status.utime = decoded_us;
      status.image_utime = msg.utime;
      status.image_seq = seq;
      return;
    }
    last_step_utime_ = 0;  // a new stream: no frame-to-frame change to learn the plane from
    data_.plane_est.have_prev = false;
    have_latency_ = false;  // and a new camera clock
  }
  last_frame_utime_ = msg.utime;
  // Fresh frames: the camera's clock and this one's differ by an unknown offset, so a frame's
  // delay (arrival - utime) is judged against the least delay of the stream, which may rise by
  // kClockDriftPerUs (a clock running 0.1 % apart, a slower route); a frame more than
  // max_age_ms over it waited somewhere (this process paused, a backlog): not served. A
  // virtual clock (the lockstep simulator's, metadata "clock") has no age to judge.
  if (!virtual_clock) {
    const double lat = static_cast<double>(arrival_us) - static_cast<double>(msg.utime);
    constexpr double kClockDriftPerUs = 1e-3;
    const double floor =
        have_latency_ ? min_latency_ + kClockDriftPerUs * static_cast<double>(arrival_us - min_latency_at_) : lat;
    if (!have_latency_ || lat <= floor) {
      have_latency_ = true;
      min_latency_ = lat;
      min_latency_at_ = arrival_us;
    }
    excess_us_ = lat > floor ? lat - floor : 0.0;
    if (excess_us_ > config_.max_age_ms * 1e3) {
      ++status.old_frames;
      fault(S::FAULT_OLD_FRAME, decoded_us, msg.utime, seq);
      return;
    }
  }
  // the camera time between the two frames the plane estimate compares (0: none, or odd)
  const double dt = last_step_utime_ > 0 ? (static_cast<double>(msg.utime) - static_cast<double>(last_step_utime_)) * 1e-6 : 0.0;
  data_.dt = dt > 0 && dt < 1.0 ? dt : 0.0;
  last_step_utime_ = msg.utime;
  // (the alignment state is the search's while one runs: read only when none does)
  if (acquirer_ && (!acquirer_->idle() || !data_.homography.valid) && !acquired(view, decoded_us, msg.utime, seq))
    return;
  const StepResult r = servo_step(model_, data_, view, nullptr);
  if (acquirer_ && r.status == StepStatus::not_aligned && data_.homography.retry) {
    acquirer_->start_from_top();
    answer_acquiring(decoded_us, msg.utime, seq);
    return;
  }
  ++status.iteration;
  for (int i = 0; i < 6; ++i) {
    status.features[i] = r.s[i];
    status.error[i] = r.e[i];
  }
  status.error_norm = r.error_norm;
  status.condition = r.condition;
  status.ssd = r.ssd;
  switch (r.status) {
    case StepStatus::ok: break;
    case StepStatus::bad_image: fault(S::FAULT_LAYOUT, decoded_us, msg.utime, seq); return;
    case StepStatus::size_mismatch: fault(S::FAULT_SIZE, decoded_us, msg.utime, seq); return;
    case StepStatus::non_finite: fault(S::FAULT_NON_FINITE, decoded_us, msg.utime, seq); return;
    case StepStatus::ill_conditioned: fault(S::FAULT_ILL_CONDITIONED, decoded_us, msg.utime, seq); return;
    case StepStatus::not_aligned: fault(S::FAULT_NOT_ALIGNED, decoded_us, msg.utime, seq); return;
    case StepStatus::fallback_desired:
    case StepStatus::damped: break;  // degraded but defined: the twist is published below
  }
  // at the goal by the estimate, yet the view is not the taught one: a wrong alignment, not
  // served (tracking goes on: the fault clears when the views match or the estimate moves)
  if (step_goal_mismatch(config_, model_, r)) {
    fault(S::FAULT_GOAL_MISMATCH, decoded_us, msg.utime, seq);
    return;
  }
  std::int32_t degraded = S::FAULT_NONE;
  if (r.status == StepStatus::fallback_desired) degraded = S::FAULT_FALLBACK_DESIRED;
  if (r.status == StepStatus::damped) degraded = S::FAULT_DAMPED;
  // Converged: the active mode's error below its threshold for enough frames in a row.
  converged_ = judge_.update(config_, model_, r);
  // at the goal by the rule, but the taught view is seen elsewhere too: served on, not claimed
  if (judge_.ambiguous_rest()) degraded = S::FAULT_AMBIGUOUS_GOAL;
  status.fault = degraded;
  if (converged_) {
    status.mode = S::MODE_CONVERGED;
    fill_twist(Vector6d::Zero(), kTwistConverged, decoded_us, msg.utime, seq);
  } else {
    status.mode = model_.config.method == Method::homography ? S::MODE_HOMOGRAPHY
                  : r.mode == ServoMode::luminance              ? S::MODE_LUMINANCE
                                                                : S::MODE_MOMENTS;
    Vector6d v = r.twist;
    // from the twist last published (zero after a hold), over the camera's frame time: always
    // (a limit that is not a positive number allows no change)
    if (data_.dt > 0) frame_dt_ = data_.dt;
    limit_acceleration(twist_vector(twist), &v, frame_dt_, config_.max_linear_accel, config_.max_angular_accel);
    fill_twist(v, degraded ? kTwistDegraded : 0, decoded_us, msg.utime, seq);
  }
}

void Controller::answer_acquiring(std::int64_t now_us, std::int64_t image_utime, std::int64_t seq) {
  hold(S::FAULT_ACQUIRING);
  status.mode = S::MODE_ACQUIRING;
  fill_twist(Vector6d::Zero(), twist_fault(S::FAULT_ACQUIRING), now_us, image_utime, seq);
}

bool Controller::acquired(const ImageView& view, std::int64_t now_us, std::int64_t image_utime, std::int64_t seq) {
  if (acquirer_->idle()) {  // a search on this frame; the frames meanwhile are answered at once
    acquirer_->start(view);
    answer_acquiring(now_us, image_utime, seq);
    return false;
  }
  if (!acquirer_->ready()) {
    answer_acquiring(now_us, image_utime, seq);
    return false;
  }
  const HomographyResult found = acquirer_->take();
  status.acquisition_us = static_cast<float>(acquirer_->last_search_us());
  if (found.ok) return true;  // this frame tracked from it (the camera held still meanwhile)
  // the taught image is not in the frame searched: this one is refused, and searched afresh
  acquirer_->start(view);
  fault(S::FAULT_NOT_ALIGNED, now_us, image_utime, seq);
  return false;
}

void Controller::on_decode_error(std::int64_t arrival_us) {
  ++status.images_rejected;
  fault(S::FAULT_DECODE, arrival_us, 0, -1);
}

void Controller::on_watchdog(std::int64_t now_us) { fault(S::FAULT_WATCHDOG, now_us, 0, -1); }

void Controller::on_shutdown(std::int64_t now_us) {
  fill_twist(Vector6d::Zero(), 0, now_us, 0, -1);
  status.mode = S::MODE_STOPPED;
}

void Controller::on_output_twist(const phomo::twist_t& t, std::int64_t now_us) {
  if (t.instance == twist.instance) return;  // our own, looped back
  ++foreign_twists;
  last_foreign_us_ = now_us;
}

bool Controller::expire_if_old(std::int64_t arrival_us, std::int64_t now_us) {
  if (!twist_due || twist.status >= 100) return false;  // no twist, or already a fault's zero one
  if (excess_us_ + static_cast<double>(now_us - arrival_us) <= config_.max_age_ms * 1e3) return false;
  ++status.old_frames;
  // the twist already filled (its seq kept: one twist per publication) made a zero one
  for (phomo::twist_t* t : {&twist, &flange_twist})
    for (int i = 0; i < 3; ++i) t->linear[i] = t->angular[i] = 0.0;
  twist.status = flange_twist.status = twist_fault(S::FAULT_OLD_FRAME);
  hold(S::FAULT_OLD_FRAME);
  return true;
}

void Controller::published(std::int64_t arrival_us, std::int64_t publish_us) {
  const double total = static_cast<double>(publish_us - arrival_us);
  status.total_us = static_cast<float>(total);
  status.image_age_us = static_cast<float>(excess_us_ + total);
  if (total > config_.deadline_ms * 1e3) {
    ++status.deadline_misses;
    ++status.misses_in_row;
  } else {
    status.misses_in_row = 0;
  }
}

}  // namespace phomo
