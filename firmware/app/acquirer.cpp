#include "acquirer.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>

namespace phomo {

namespace {
double now_us() {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The worker runs beside the frame path, never ahead of it: normal scheduling (a thread
// inherits SCHED_FIFO from a real-time process), a lower priority than the frame thread's
// (nice 5: a quarter of a core it shares with a busy process, more when the core is free),
// and off the CPU the process was pinned to when there are others.
void below_the_frame_path() {
  sched_param p{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &p);
  setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), 5);
  cpu_set_t mine;
  CPU_ZERO(&mine);
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  if (sched_getaffinity(0, sizeof mine, &mine) == 0 && CPU_COUNT(&mine) == 1 && online > 1) {
    cpu_set_t others;
    CPU_ZERO(&others);
    for (long c = 0; c < online && c < CPU_SETSIZE; ++c)
      if (!CPU_ISSET(c, &mine)) CPU_SET(c, &others);
    sched_setaffinity(0, sizeof others, &others);  // best effort: the search runs either way
  }
}
}  // namespace

Acquirer::Acquirer(const HomographyModel& model, HomographyData* data, Run run)
    : model_(model), run_(run), data_(data) {
  if (run_ == Run::beside) thread_ = std::thread([this] { worker(); });
}

Acquirer::~Acquirer() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
    gate_open_ = true;
  }
  cv_.notify_all();
  thread_.join();  // a search under way ends first (at most about a second: the widened stage of a half view)
}

void Acquirer::start(const ImageView& frame) {
  data_->valid = false;  // a search, not a tracked frame
  prepare_homography_frame(model_, *data_, frame);  // a frame it refuses is not prepared: the search fails
  hand_over();
}

void Acquirer::start_from_top() {
  data_->valid = true;  // tracked, from the last alignment
  // the near run too when the frame path stopped it at its budget (homography.hpp)
  data_->stage = data_->retry_near ? TrackStage::rest : TrackStage::from_top;
  hand_over();
}

void Acquirer::hand_over() {
  ++searches_;
  if (run_ == Run::inline_search) {
    search();
    state_.store(kDone, std::memory_order_release);
    return;
  }
  {
    std::lock_guard<std::mutex> l(m_);
    state_.store(kRequested, std::memory_order_release);
  }
  cv_.notify_one();
}

void Acquirer::search() {
  const double t0 = now_us();
  align_prepared_homography(model_, *data_, &result_);
  data_->stage = TrackStage::near;  // the frame path's tracked frames: the near start alone
  search_us_ = now_us() - t0;
}

bool Acquirer::ready() const {
  if (state_.load(std::memory_order_acquire) != kDone) return false;
  return run_ == Run::beside || !hint_;
}

HomographyResult Acquirer::take() {
  state_.store(kIdle, std::memory_order_release);
  return result_;
}

void Acquirer::gate(bool open) {
  {
    std::lock_guard<std::mutex> l(m_);
    gate_open_ = open;
  }
  cv_.notify_all();
}

void Acquirer::worker() {
  below_the_frame_path();
  std::unique_lock<std::mutex> l(m_);
  for (;;) {
    cv_.wait(l, [&] { return stop_ || (gate_open_ && state_.load(std::memory_order_acquire) == kRequested); });
    if (stop_) return;
    l.unlock();
    search();
    l.lock();
    state_.store(kDone, std::memory_order_release);
  }
}

}  // namespace phomo
