// Progress + cancellation for long operations (OpenVDB's util::NullInterrupter idiom).
// A node never prints progress itself: it calls checkpoint()/wasInterrupted() with a fraction in
// [0,1]; the engine renders a bar on a TTY or plain lines otherwise, and cancels on Ctrl-C.
#pragma once
#include <atomic>
#include <functional>
#include <string>

#include "lodgraph/error.hpp"

namespace lodgraph {

class Interrupter {
 public:
  using ProgressFn = std::function<void(float)>;
  Interrupter() = default;
  Interrupter(const std::atomic<bool>* cancelFlag, ProgressFn progress, const std::atomic<bool>* cancelFlag2 = nullptr)
      : cancel_(cancelFlag), cancel2_(cancelFlag2), progress_(std::move(progress)) {}

  // Report progress (fraction < 0: unknown) and return true if the operation must stop.
  bool wasInterrupted(float fraction = -1.f) {
    if (fraction >= 0.f && progress_) progress_(fraction);
    return cancelled();
  }
  // Same, but throws Cancelled when the operation must stop.
  void checkpoint(float fraction = -1.f) {
    if (wasInterrupted(fraction)) throw Cancelled();
  }
  bool cancelled() const {
    return (cancel_ && cancel_->load(std::memory_order_relaxed)) || (cancel2_ && cancel2_->load(std::memory_order_relaxed));
  }

  // OpenVDB interrupter interface, so an Interrupter can be passed to openvdb::tools directly.
  void start(const char* = nullptr) {}
  void end() {}
  bool wasInterrupted(int percent) { return wasInterrupted(percent < 0 ? -1.f : percent / 100.f); }

 private:
  const std::atomic<bool>* cancel_ = nullptr;
  const std::atomic<bool>* cancel2_ = nullptr;
  ProgressFn progress_;
};

}  // namespace lodgraph
