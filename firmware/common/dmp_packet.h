// MotionApps 2.0 DMP facts: FIFO packet layout, rate divisor, quaternion sanity.
//
// Owns the arithmetic on DMP packets and rates. Plain C++11, header only, so the host unit
// tests cover it. Must not do I2C.
#ifndef ARMCAP_DMP_PACKET_H
#define ARMCAP_DMP_PACKET_H

#include <stdint.h>

namespace armcap {

/// The DMP's base output rate, Hz; it outputs 200 / (1 + divisor) Hz.
const uint16_t DMP_BASE_RATE_HZ = 200;
/// |q|^2 of a unit quaternion in Q14.
const int64_t Q14_NORM2 = 268435456LL;

/// DMP rate divisor for a requested rate (rounded to the nearest achievable rate).
inline uint8_t dmp_rate_divisor(uint16_t rate_hz) {
  if (rate_hz == 0 || rate_hz >= DMP_BASE_RATE_HZ) return 0;
  const uint16_t d = static_cast<uint16_t>((DMP_BASE_RATE_HZ + rate_hz / 2) / rate_hz);
  return static_cast<uint8_t>(d > 256 ? 255 : d - 1);
}

/// Rate a divisor really gives, Hz.
inline uint16_t dmp_rate_hz(uint8_t divisor) {
  return static_cast<uint16_t>(DMP_BASE_RATE_HZ / (1u + divisor));
}

/// Quaternion w, x, y, z in Q14 from a packet: the top 16 bits of each big-endian Q30 word.
inline void dmp_quat_q14(const uint8_t* packet, int16_t q[4]) {
  for (int i = 0; i < 4; ++i) {
    q[i] = static_cast<int16_t>((packet[4 * i] << 8) | packet[4 * i + 1]);
  }
}

/// True if a Q14 quaternion's norm lies within [0.8, 1.2] of one: a misaligned FIFO read
/// gives garbage that almost never passes.
inline bool plausible_quat(const int16_t q[4]) {
  int64_t n2 = 0;
  for (int i = 0; i < 4; ++i) n2 += static_cast<int64_t>(q[i]) * q[i];
  return n2 * 10 >= Q14_NORM2 * 8 && n2 * 10 <= Q14_NORM2 * 12;
}

}  // namespace armcap

#endif
