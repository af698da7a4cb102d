// I2C register access with TCA9548A routing (see i2c_bus.h).
#include "i2c_bus.h"

#include "firmware_config.h"

namespace armcap {

void I2cBus::begin(TwoWire* wire, bool has_mux, uint8_t mux_address, uint32_t clock_hz) {
  wire_ = wire;
  has_mux_ = has_mux;
  mux_address_ = mux_address;
  wire_->begin();
  wire_->setClock(clock_hz);
  invalidate_mux();
}

bool I2cBus::select(int8_t channel) {
  if (!has_mux_) return channel == DIRECT;
  const uint8_t mask = channel == DIRECT ? 0 : static_cast<uint8_t>(1u << (channel & 7));
  if (mask == mux_mask_) return true;
  wire_->beginTransmission(mux_address_);
  wire_->write(mask);
  if (wire_->endTransmission() != 0) {
    invalidate_mux();
    return false;
  }
  mux_mask_ = mask;
  return true;
}

bool I2cBus::write_reg(uint8_t addr, uint8_t reg, uint8_t value) {
  wire_->beginTransmission(addr);
  wire_->write(reg);
  wire_->write(value);
  return wire_->endTransmission() == 0;
}

bool I2cBus::read_regs(uint8_t addr, uint8_t reg, uint8_t* out, size_t n) {
  if (n == 0 || n > MAX_CHUNK) return false;
  wire_->beginTransmission(addr);
  wire_->write(reg);
  if (wire_->endTransmission() != 0) return false;
  const size_t got = wire_->requestFrom(addr, static_cast<uint8_t>(n));
  if (got != n) {
    while (wire_->available()) wire_->read();
    return false;
  }
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<uint8_t>(wire_->read());
  return true;
}

bool I2cBus::read_fifo(uint8_t addr, uint8_t reg, uint8_t* out, size_t n) {
  while (n > 0) {
    size_t chunk = MAX_CHUNK;
    if (n < chunk) chunk = n;
    if (!read_regs(addr, reg, out, chunk)) return false;
    out += chunk;
    n -= chunk;
  }
  return true;
}

}  // namespace armcap
