// When a wireless board (re)connects: the Wi-Fi reconnect state machine with back-off, and
// the ESP-NOW delivery watch.
//
// Owns the decisions only (time injected, no radio calls), so host tests can walk every
// transition. Must not call the radio: the board core does what the returned Action says.
#ifndef ARMCAP_LINK_SUPERVISOR_H
#define ARMCAP_LINK_SUPERVISOR_H

#include <stdint.h>

namespace armcap {

/// Timing of the Wi-Fi state machine.
struct ReconnectSettings {
  /// An attempt that has not associated after this long is abandoned, ms.
  uint32_t connect_timeout_ms;
  /// Wait before the first retry after a loss or failed attempt, ms (doubles per failure).
  uint32_t backoff_min_ms;
  /// Longest wait between attempts, ms.
  uint32_t backoff_max_ms;
};

/// Wi-Fi station supervisor: CONNECTING -> UP -> (loss) WAITING -> CONNECTING ...
class WifiSupervisor {
 public:
  /// What the caller must do now.
  enum Action {
    NONE = 0,
    START = 1,      ///< begin an attempt (stop any old one first)
    CONNECTED = 2,  ///< the link is up: power save off, open the socket, say HELLO
    LOST = 3,       ///< the link went down: stop sending
    GIVE_UP = 4,    ///< the attempt timed out: stop it, wait
  };
  enum State { CONNECTING = 0, UP = 1, WAITING = 2 };

  WifiSupervisor();
  /// Start supervising; the first update() returns START.
  void begin(const ReconnectSettings& s, uint32_t now_ms);
  /// Call every loop with whether the radio is associated.
  Action update(uint32_t now_ms, bool associated);
  State state() const { return state_; }
  bool up() const { return state_ == UP; }
  /// Times the link came back after having been up (saturates at 0xFFFF).
  uint16_t reconnects() const { return reconnects_; }
  /// Attempts started so far.
  uint32_t attempts() const { return attempts_; }
  /// Wait before the next retry, ms.
  uint32_t backoff_ms() const { return backoff_ms_; }

 private:
  void wait(uint32_t now_ms);
  ReconnectSettings s_;
  State state_;
  bool started_;
  bool ever_up_;
  uint16_t reconnects_;
  uint32_t attempts_;
  uint32_t backoff_ms_;
  uint32_t since_ms_;  // attempt start (CONNECTING) or retry time (WAITING)
};

/// ESP-NOW has no association: the link counts as lost after this many deliveries in a row
/// failed (no ACK from the dongle), and as back at the first ACK.
class DeliveryWatch {
 public:
  enum Event { NONE = 0, LOST = 1, BACK = 2 };
  explicit DeliveryWatch(uint32_t lost_after_failures)
      : lost_after_(lost_after_failures), failures_(0), lost_(false), reconnects_(0) {}
  /// Feed the deliveries since the last call.
  Event update(uint32_t ok, uint32_t failed);
  bool lost() const { return lost_; }
  uint16_t reconnects() const { return reconnects_; }

 private:
  uint32_t lost_after_;
  uint32_t failures_;
  bool lost_;
  uint16_t reconnects_;
};

}  // namespace armcap

#endif
