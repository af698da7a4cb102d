// Reconnect state machine and ESP-NOW delivery watch (see link_supervisor.h).
#include "link_supervisor.h"

namespace armcap {

namespace {
const uint16_t COUNTER_MAX = 0xFFFF;
void bump(uint16_t& c) {
  if (c < COUNTER_MAX) ++c;
}
/// Wrap-safe "now has reached t".
bool reached(uint32_t now_ms, uint32_t t_ms) { return static_cast<int32_t>(now_ms - t_ms) >= 0; }
}  // namespace

WifiSupervisor::WifiSupervisor()
    : state_(CONNECTING), started_(false), ever_up_(false), reconnects_(0), attempts_(0),
      backoff_ms_(0), since_ms_(0) {
  s_.connect_timeout_ms = s_.backoff_min_ms = s_.backoff_max_ms = 0;
}

void WifiSupervisor::begin(const ReconnectSettings& s, uint32_t now_ms) {
  s_ = s;
  state_ = CONNECTING;
  started_ = false;
  backoff_ms_ = s.backoff_min_ms;
  since_ms_ = now_ms;
}

// Wait the current back-off, and double it for the next failure.
void WifiSupervisor::wait(uint32_t now_ms) {
  state_ = WAITING;
  since_ms_ = now_ms + backoff_ms_;
  backoff_ms_ = backoff_ms_ * 2 > s_.backoff_max_ms ? s_.backoff_max_ms : backoff_ms_ * 2;
}

WifiSupervisor::Action WifiSupervisor::update(uint32_t now_ms, bool associated) {
  if (!started_) {
    started_ = true;
    ++attempts_;
    since_ms_ = now_ms;
    return START;
  }
  switch (state_) {
    case UP:
      if (associated) return NONE;
      backoff_ms_ = s_.backoff_min_ms;
      wait(now_ms);
      return LOST;
    case CONNECTING:
    case WAITING:
      if (associated) {  // also when the driver re-associated while we waited
        if (ever_up_) bump(reconnects_);
        ever_up_ = true;
        state_ = UP;
        backoff_ms_ = s_.backoff_min_ms;
        return CONNECTED;
      }
      if (state_ == CONNECTING) {
        if (!reached(now_ms, since_ms_ + s_.connect_timeout_ms)) return NONE;
        wait(now_ms);
        return GIVE_UP;
      }
      if (!reached(now_ms, since_ms_)) return NONE;
      state_ = CONNECTING;
      since_ms_ = now_ms;
      ++attempts_;
      return START;
  }
  return NONE;
}

DeliveryWatch::Event DeliveryWatch::update(uint32_t ok, uint32_t failed) {
  if (ok > 0) {
    failures_ = 0;
    if (!lost_) return NONE;
    lost_ = false;
    bump(reconnects_);
    return BACK;
  }
  failures_ += failed;
  if (lost_ || failures_ < lost_after_) return NONE;
  lost_ = true;
  return LOST;
}

}  // namespace armcap
