// A device clock as portable code sees it (millis()/micros() on a board, a fake in tests).
//
// Owns the interface only. Must not be implemented here: sketches and host fakes do.
#ifndef ARMCAP_CLOCK_H
#define ARMCAP_CLOCK_H

#include <stdint.h>

namespace armcap {

/// The device's free-running clocks (both wrap: ms after ~49.7 days, µs after ~71.6 min).
class Clock {
 public:
  virtual ~Clock() {}
  virtual uint32_t now_ms() = 0;
  virtual uint32_t now_us() = 0;
};

}  // namespace armcap

#endif
