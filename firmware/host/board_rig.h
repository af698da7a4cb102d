// One simulated ESP32 board's sensor side for host runs: a GY-87 (fake MPU6050 with its
// HMC5883L) alone on its own I2C bus, and the firmware configuration that names it.
//
// Owns the wiring of one board and a copy of its FirmwareConfig with the board's sensor id.
// Must not run anything: the sims and tests drive the board core.
#ifndef ARMCAP_BOARD_RIG_H
#define ARMCAP_BOARD_RIG_H

#include <stdint.h>

#include "Wire.h"
#include "fake_i2c.h"
#include "firmware_config.h"

/// A board's GY-87 on its own bus, and the config that uses it.
struct BoardRig {
  FakeBus bus;
  FakeMpu6050 mpu;
  FakeHmc5883l hmc;
  TwoWire wire;
  TwoWire* wires[1];
  armcap::SensorSlot slot[1];
  armcap::FirmwareConfig fw;

  /// Wire the board; `base` supplies everything but the sensor id (its first table row).
  BoardRig(uint8_t sensor_id, double yaw_rate_dps, const armcap::FirmwareConfig& base)
      : mpu(yaw_rate_dps), fw(base) {
    mpu.aux = &hmc;
    bus.attach(&mpu);
    wire.bus = &bus;
    wires[0] = &wire;
    slot[0] = base.sensors[0];
    slot[0].id = sensor_id;
    fw.sensors = slot;
    fw.sensor_count = 1;
  }
};

#endif
