// Minimal TwoWire declaration for the cross-compile check (`make cross`): the calls
// i2c_bus.cpp makes, with the Arduino-ESP32 signatures. Not a driver: nothing links.
// Must not grow beyond what the portable code uses.
#ifndef ARMCAP_CROSS_WIRE_H
#define ARMCAP_CROSS_WIRE_H

#include <stddef.h>
#include <stdint.h>

class TwoWire {
 public:
  bool begin();
  bool setClock(uint32_t frequency);
  void beginTransmission(uint8_t address);
  size_t write(uint8_t data);
  size_t write(const uint8_t* data, size_t quantity);
  uint8_t endTransmission(bool sendStop = true);
  uint8_t requestFrom(uint8_t address, uint8_t size);
  int available();
  int read();
};

extern TwoWire Wire;
extern TwoWire Wire1;

#endif
