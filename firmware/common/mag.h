// Magnetometer of one GY-87, reached through the MPU6050's I2C bypass: HMC5883L or QMC5883L.
//
// Owns detection, configuration, and reading raw X, Y, Z in that order. Must not touch the
// MPU6050 (the caller enables the bypass) or the mux (the caller selects the channel).
#ifndef ARMCAP_MAG_H
#define ARMCAP_MAG_H

#include <stdint.h>

#include "i2c_bus.h"

namespace armcap {

/// HELLO `mag` codes.
enum MagKind { MAG_NONE = 0, MAG_HMC5883L = 1, MAG_QMC5883L = 2 };

/// Raw value the HMC5883L reports for an overflowed axis (used for the QMC5883L's flag too).
const int16_t MAG_OVERFLOW = -4096;

/// Outcome of one poll.
enum MagPoll { MAG_BUS_ERROR = -1, MAG_NOT_DUE = 0, MAG_FRESH = 1, MAG_NOT_READY = 2 };

/// One magnetometer: HMC5883L at 0x1E ("H43" id) or QMC5883L at 0x0D (chip id 0xFF).
class Magnetometer {
 public:
  Magnetometer() : kind_(MAG_NONE), last_ms_(0), has_reading_(false) {
    xyz_[0] = xyz_[1] = xyz_[2] = 0;
  }
  /// Probe both chips and configure the one found; MAG_NONE if neither answers.
  MagKind detect(I2cBus& bus);
  /// Read a new value if one is due (the chips run at 75 / 100 Hz).
  MagPoll poll(I2cBus& bus, uint32_t now_ms);
  MagKind kind() const { return kind_; }
  /// Scale for HELLO, LSB per gauss (0 when absent).
  float lsb_per_gauss() const;
  bool has_reading() const { return has_reading_; }
  const int16_t* xyz() const { return xyz_; }

 private:
  bool configure_hmc(I2cBus& bus);
  bool configure_qmc(I2cBus& bus);
  MagPoll read_hmc(I2cBus& bus);
  MagPoll read_qmc(I2cBus& bus);
  MagKind kind_;
  uint32_t last_ms_;
  bool has_reading_;
  int16_t xyz_[3];
};

}  // namespace armcap

#endif
