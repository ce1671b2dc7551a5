// The homography's search for the taught image in a frame (acquisition: the first frame, or
// any frame after the alignment was lost), off the frame path. A search costs tens to
// hundreds of milliseconds, several per-frame deadlines; while it runs, every frame is
// answered at once with a zero twist (MODE_ACQUIRING), and the frame after it ends is
// tracked from what it found.
//
// Two ways to run the same search on the same copy of a frame, with the same result bit for
// bit:
//   beside  a worker thread (started once, at construction), niced below the frame path and
//           off a CPU the process was pinned to: the live controller.
//   inline  on the caller's thread, when the search starts: replay and tests. Its result is
//           ready from the next frame on, unless the caller says the live run was still
//           searching at that frame (replay reads it from the recorded twists), so that a
//           replay answers every frame as the live run did.
// The search works in the frame path's own HomographyData: the frame's levels are built on
// the frame path when the search starts (prepare_homography_frame, a millisecond or two), the
// search runs on them (align_prepared_homography) and leaves the alignment found there. The
// frame path does not touch that data while a search is under way (its frames are answered
// without a step), so a search costs neither a copy of the frame nor a second set of levels.
// Nothing is allocated after construction.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

#include "homography.hpp"

namespace phomo {

class Acquirer {
 public:
  enum class Run { inline_search, beside };
  // data: the frame path's alignment state, which the search uses and leaves its result in
  Acquirer(const HomographyModel& model, HomographyData* data, Run run);
  ~Acquirer();
  Acquirer(const Acquirer&) = delete;
  Acquirer& operator=(const Acquirer&) = delete;

  // No search started, or its result taken.
  bool idle() const { return state_.load(std::memory_order_acquire) == kIdle; }
  // Builds the frame's levels and starts a search on them (idle only).
  void start(const ImageView& frame);
  // A tracked frame's near start did not verify (HomographyData::retry, its levels still
  // prepared): starts its run coarse to fine from the top, from the same start (idle only);
  // when the near start stopped at its budget (retry_near), the near run in full first.
  // The data's stage is near again once it ended: the frame path's tracked frames are.
  void start_from_top();
  // The search started has ended. inline: unless still_searching_hint says the live run had
  // not yet ended at this frame.
  bool ready() const;
  // The result of the search that ended (ready only), and back to idle. When ok, the
  // HomographyData holds the alignment found (valid): the warm start of the next tracked frame.
  HomographyResult take();
  // Searches started, in all (runs from the top included).
  std::int64_t searches() const { return searches_; }
  // The last search's wall time (us), on whichever thread ran it.
  double last_search_us() const { return search_us_; }
  // replay: the recorded twist of the next frame said the live search was still running
  void still_searching_hint(bool v) { hint_ = v; }
  // tests: a gate the worker waits at before each search (closed: no search ends until it
  // opens), so that a test can show the frame path never waits for the search
  void gate(bool open);

 private:
  static constexpr int kIdle = 0, kRequested = 1, kDone = 2;
  void hand_over();  // the prepared search to the worker (or run now, inline)
  void search();
  void worker();

  const HomographyModel& model_;
  Run run_;
  HomographyData* data_;
  HomographyResult result_;
  double search_us_ = 0;
  std::int64_t searches_ = 0;
  bool hint_ = false;
  std::atomic<int> state_{kIdle};
  std::mutex m_;
  std::condition_variable cv_;
  bool stop_ = false, gate_open_ = true;
  std::thread thread_;
};

}  // namespace phomo
