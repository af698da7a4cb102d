// What a sketch tells the shared sensor firmware: its sensor table, buses and timings.
//
// Owns the shapes of that configuration (SensorSlot, SensorSettings, FirmwareConfig) and the
// limits the shared code is built for. Each sketch fills them in its own config.h: the values
// belong to the sketch, the shapes to this library. Plain C++11, no Arduino headers.
// Must not hold any board's values.
#ifndef ARMCAP_FIRMWARE_CONFIG_H
#define ARMCAP_FIRMWARE_CONFIG_H

#include <stdint.h>

namespace armcap {

/// No TCA9548A channel: the board sits directly on the bus.
const int8_t DIRECT = -1;
/// Most sensors one controller runs (HELLO must fit one frame: 8 x 23 bytes + firmware name).
const uint8_t MAX_SENSORS = 8;
/// Most I2C controllers one controller drives (Wire and Wire1).
const uint8_t MAX_BUSES = 2;
/// TCA9548A address with A0..A2 tied low.
const uint8_t TCA9548A_DEFAULT_ADDRESS = 0x70;

/// Where one GY-87 is connected.
struct SensorSlot {
  uint8_t id;           ///< sensor id in SAMPLE/HELLO/STATUS (mapped to a segment by the host)
  uint8_t bus;          ///< index into the sketch's TwoWire list (0 = Wire, 1 = Wire1)
  int8_t mux_channel;   ///< TCA9548A channel 0..7, or DIRECT
  uint8_t mpu_address;  ///< 0x68 (AD0 low) or 0x69 (AD0 high)
  int16_t gyro_offset[3];   ///< MPU6050 XG/YG/ZG_OFFS_USR (from IMU_Zero), 0 = factory
  int16_t accel_offset[3];  ///< MPU6050 XA/YA/ZA_OFFS (from IMU_Zero), 0 = keep chip's own
};

/// How every sensor of a controller runs.
struct SensorSettings {
  /// DMP output rate, Hz (200 / (1 + divisor): 200, 100, 66, 50 ... are exact).
  uint16_t dmp_rate_hz;
  /// Cut-off of the optional first-order low-pass on raw accel/gyro, Hz (0 = off).
  float lpf_cutoff_hz;
  /// Samples carry the settling flag for this long after a DMP init, ms.
  uint32_t settling_ms;
  /// First delay before retrying a sensor in error, ms (doubles up to retry_max_ms).
  uint32_t retry_min_ms;
  /// Longest retry delay, ms.
  uint32_t retry_max_ms;
};

/// Everything the shared Firmware needs from a sketch.
struct FirmwareConfig {
  const char* version;           ///< firmware name and version sent in HELLO
  const SensorSlot* sensors;     ///< the sensor table
  uint8_t sensor_count;          ///< rows in `sensors` (at most MAX_SENSORS are used)
  const bool* bus_has_mux;       ///< per bus: a TCA9548A sits on it
  uint8_t bus_count;             ///< entries in `bus_has_mux` (at most MAX_BUSES)
  uint8_t mux_address;           ///< TCA9548A address
  uint32_t i2c_clock_hz;         ///< I2C clock, Hz
  SensorSettings sensor;         ///< rates, filters, settling and retry timing
  uint32_t hello_period_ms;      ///< HELLO repeat period, ms
  uint32_t status_period_ms;     ///< STATUS period, ms (also sent at once on change)
};

}  // namespace armcap

#endif
