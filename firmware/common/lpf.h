// Optional first-order low-pass filter for raw sensor channels.
//
// Owns the filter state of one 3-axis channel. Plain C++11, header only. Must not read sensors.
#ifndef ARMCAP_LPF_H
#define ARMCAP_LPF_H

#include <stdint.h>

namespace armcap {

/// Two pi, for the RC time constant of a first-order filter.
const float TWO_PI_F = 6.28318531f;

/// First-order IIR y += a (x - y) with a = dt / (RC + dt), RC = 1 / (2 pi fc).
class LowPass3 {
 public:
  LowPass3() : alpha_(1.0f), primed_(false) { y_[0] = y_[1] = y_[2] = 0.0f; }
  /// Configure for cut-off `fc_hz` at `rate_hz`; fc <= 0 disables (output = input).
  void configure(float fc_hz, float rate_hz) {
    if (fc_hz <= 0.0f || rate_hz <= 0.0f) {
      alpha_ = 1.0f;
    } else {
      const float dt = 1.0f / rate_hz;
      const float rc = 1.0f / (TWO_PI_F * fc_hz);
      alpha_ = dt / (rc + dt);
    }
    primed_ = false;
  }
  /// Filter one reading in place (the first reading passes through and seeds the state).
  void apply(int16_t v[3]) {
    for (int i = 0; i < 3; ++i) {
      y_[i] = primed_ ? y_[i] + alpha_ * (static_cast<float>(v[i]) - y_[i]) : v[i];
      v[i] = clamp(y_[i]);
    }
    primed_ = true;
  }

 private:
  static int16_t clamp(float f) {
    if (f > 32767.0f) return 32767;
    if (f < -32768.0f) return -32768;
    return static_cast<int16_t>(f < 0 ? f - 0.5f : f + 0.5f);
  }
  float alpha_;
  float y_[3];
  bool primed_;
};

}  // namespace armcap

#endif
