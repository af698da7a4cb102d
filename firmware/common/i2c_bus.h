// One I2C controller (Due, ESP32), optionally behind a TCA9548A multiplexer.
//
// Owns register-level transfers, mux channel selection and the I2C error count of each
// transfer. Must not know about sensors beyond addresses and registers.
#ifndef ARMCAP_I2C_BUS_H
#define ARMCAP_I2C_BUS_H

#include <Wire.h>
#include <stddef.h>
#include <stdint.h>

namespace armcap {

/// Register access on one TwoWire, with the mux channel selected before every transfer.
class I2cBus {
 public:
  /// Bytes the Arduino Wire library buffers per transfer (32 on the Due).
  static const size_t MAX_CHUNK = 32;

  I2cBus() : wire_(0), has_mux_(false), mux_address_(0), mux_mask_(0xFF) {}
  /// Start the controller; `mux_address` is the TCA9548A's if `has_mux`.
  void begin(TwoWire* wire, bool has_mux, uint8_t mux_address, uint32_t clock_hz);
  /// Route the bus to `channel` (DIRECT closes every mux channel). False on NACK.
  bool select(int8_t channel);
  /// Write one register. False on NACK.
  bool write_reg(uint8_t addr, uint8_t reg, uint8_t value);
  /// Read `n` (<= MAX_CHUNK) consecutive registers. False on NACK or short read.
  bool read_regs(uint8_t addr, uint8_t reg, uint8_t* out, size_t n);
  /// Read `n` bytes from one register that pops a FIFO (any length, in chunks).
  bool read_fifo(uint8_t addr, uint8_t reg, uint8_t* out, size_t n);
  /// Forget the mux state (after a bus error the mux may have been reset).
  void invalidate_mux() { mux_mask_ = 0xFF; }
  TwoWire* wire() const { return wire_; }

 private:
  TwoWire* wire_;
  bool has_mux_;
  uint8_t mux_address_;
  uint8_t mux_mask_;  // channel mask last written; 0xFF = unknown
};

}  // namespace armcap

#endif
