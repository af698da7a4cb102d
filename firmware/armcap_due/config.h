// Build-time configuration of the armcap Due firmware: the sensor table and the rates.
//
// Owns every value a user may want to edit for their wiring (three or five sensors). Plain
// C++11 (no Arduino headers). Must not hold logic. The README's wiring diagrams match the two
// tables below.
#ifndef ARMCAP_CONFIG_H
#define ARMCAP_CONFIG_H

#include <stdint.h>

#include "firmware_config.h"

namespace armcap {

/// Firmware name and version sent in HELLO.
const char* const FIRMWARE_VERSION = "armcap-due-0.1.0";

/// I2C controllers of the Due: `Wire` (SDA 20 / SCL 21) and `Wire1` (SDA1 / SCL1).
enum BusId { BUS_WIRE = 0, BUS_WIRE1 = 1, BUS_COUNT = 2 };

// Which sensor table to build: 3 = one arm (torso, upper arm, forearm: today's wiring),
// 5 = both arms (every GY-87 on its own TCA9548A channel). Edit the number here, or pass
// -DARMCAP_SENSORS=5 to the compiler.
#ifndef ARMCAP_SENSORS
#define ARMCAP_SENSORS 3
#endif

/// Sensor ids: the one-arm ids 0, 1, 2 are the same in both tables.
enum SensorId {
  SENSOR_TORSO = 0,
  SENSOR_UPPER_ARM_RIGHT = 1,
  SENSOR_FOREARM_RIGHT = 2,
  SENSOR_UPPER_ARM_LEFT = 3,
  SENSOR_FOREARM_LEFT = 4,
};

/// MPU6050 address with AD0 low (every GY-87 as sold).
const uint8_t MPU_ADDR = 0x68;

#if ARMCAP_SENSORS == 3
/// One arm: upper arm alone on Wire1; torso and forearm on channels 0 and 1 of a TCA9548A on
/// Wire. Only one channel is open at a time. On a bus that has a mux, every GY-87 must sit
/// behind it: a board wired straight to that bus would answer at 0x68 (and its magnetometer
/// at 0x1E) together with whichever board's channel is open.
/// Columns: id, bus, mux channel, MPU address, gyro offsets, accel offsets (IMU_Zero; 0 = keep).
const SensorSlot SENSOR_TABLE[] = {
    {SENSOR_TORSO, BUS_WIRE, 0, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_UPPER_ARM_RIGHT, BUS_WIRE1, DIRECT, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_FOREARM_RIGHT, BUS_WIRE, 1, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
};
#elif ARMCAP_SENSORS == 5
/// Both arms: all five GY-87 behind the TCA9548A on Wire, one channel each (the HMC5883L's
/// address is fixed, so no two boards may share a channel); Wire1 stays free.
const SensorSlot SENSOR_TABLE[] = {
    {SENSOR_TORSO, BUS_WIRE, 0, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_UPPER_ARM_RIGHT, BUS_WIRE, 1, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_FOREARM_RIGHT, BUS_WIRE, 2, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_UPPER_ARM_LEFT, BUS_WIRE, 3, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
    {SENSOR_FOREARM_LEFT, BUS_WIRE, 4, MPU_ADDR, {0, 0, 0}, {0, 0, 0}},
};
#else
#error "ARMCAP_SENSORS must be 3 or 5"
#endif
/// Number of rows in SENSOR_TABLE.
const uint8_t SENSOR_COUNT = sizeof(SENSOR_TABLE) / sizeof(SENSOR_TABLE[0]);

/// TCA9548A address (A0..A2 low).
const uint8_t TCA9548A_ADDRESS = TCA9548A_DEFAULT_ADDRESS;
/// Which buses carry a TCA9548A (index = BusId).
const bool BUS_HAS_MUX[BUS_COUNT] = {true, false};
/// I2C clock, Hz (400 kHz fast mode; the GY-87 has 2.2 kΩ pull-ups to 3.3 V on board).
const uint32_t I2C_CLOCK_HZ = 400000;

/// DMP output rate, Hz. The MotionApps 2.0 DMP runs at 200 Hz / (1 + divisor): 200, 100, 66,
/// 50, 40 ... are exact; other values round to the nearest divisor.
const uint16_t DMP_RATE_HZ = 100;
/// Cut-off of the optional first-order low-pass on raw accel/gyro, Hz (0 = off). Sent in HELLO.
const float RAW_LPF_CUTOFF_HZ = 0.0f;
/// After DMP init the yaw drifts strongly for about this long: samples carry the settling flag.
const uint32_t SETTLING_MS = 15000;

/// Baud rate of the programming port (UART to the 16U2).
const uint32_t PROGRAMMING_PORT_BAUD = 115200;
/// HELLO period, ms.
const uint32_t HELLO_PERIOD_MS = 5000;
/// STATUS period, ms (also sent at once when any sensor's state or error changes).
const uint32_t STATUS_PERIOD_MS = 1000;
/// Delay before retrying a sensor in error, ms (doubles up to RETRY_MAX_MS).
const uint32_t RETRY_MIN_MS = 500;
/// Longest retry delay, ms.
const uint32_t RETRY_MAX_MS = 8000;

/// The values above, as the shared firmware takes them.
const FirmwareConfig FIRMWARE_CONFIG = {
    FIRMWARE_VERSION,
    SENSOR_TABLE,
    SENSOR_COUNT,
    BUS_HAS_MUX,
    BUS_COUNT,
    TCA9548A_ADDRESS,
    I2C_CLOCK_HZ,
    {DMP_RATE_HZ, RAW_LPF_CUTOFF_HZ, SETTLING_MS, RETRY_MIN_MS, RETRY_MAX_MS},
    HELLO_PERIOD_MS,
    STATUS_PERIOD_MS,
};

}  // namespace armcap

#endif
