// Build-time configuration of the armcap ESP32 sensor board: how it reaches the host (Wi-Fi
// UDP or ESP-NOW to the dongle), the network, its GY-87, pins and timings.
//
// Owns every value a user edits per board. Plain C++11 (no Arduino headers). Must not hold
// logic. Give every board its own SENSOR_ID (the host maps ids to body segments): the Due's
// numbering is 0 torso, 1 right upper arm, 2 right forearm, 3 left upper arm, 4 left forearm.
#ifndef ARMCAP_ESP32_CONFIG_H
#define ARMCAP_ESP32_CONFIG_H

#include <stdint.h>

#include "firmware_config.h"
#include "sender.h"
#include "wireless.h"

namespace armcap {
namespace board {

/// Firmware name and version sent in HELLO.
const char* const FIRMWARE_VERSION = "armcap-esp32-0.1.0";

// ---- How the board talks to the host -------------------------------------------------------
/// link_kind::WIFI_UDP: join the Wi-Fi network below and send UDP datagrams to HOST_ADDRESS.
/// link_kind::ESPNOW: send ESP-NOW packets to the armcap dongle (no access point needed).
const uint8_t TRANSPORT = link_kind::WIFI_UDP;

// ---- Wi-Fi UDP -----------------------------------------------------------------------------
/// Network name and password (2.4 GHz: the ESP32-C3 has no 5 GHz radio).
const char* const WIFI_SSID = "armcap-lab";
const char* const WIFI_PASSWORD = "change-me";
/// The computer running armcap, dotted IPv4 (same subnet as the board; give it a fixed
/// address or a DHCP reservation).
const char* const HOST_ADDRESS = "192.168.1.50";
/// UDP port armcap listens on (allow it in the host's firewall).
const uint16_t HOST_PORT = 47800;
/// UDP port the board sends from and listens on for commands (armcap answers to the source).
const uint16_t LOCAL_PORT = 47800;

// ---- ESP-NOW -------------------------------------------------------------------------------
/// Wi-Fi channel shared with the dongle (its config.h DONGLE_CHANNEL): 1, 6 or 11.
const uint8_t ESPNOW_CHANNEL = 1;
/// The dongle's MAC (it logs it when armcap opens its port). All 0xFF = broadcast: works
/// without setup, but broadcasts get no ACK, so no retries and no link-loss detection.
const uint8_t DONGLE_MAC[MAC_LEN] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};

// ---- The GY-87 -----------------------------------------------------------------------------
/// This board's sensor id.
const uint8_t SENSOR_ID = 2;
/// I2C pins (ESP32-C3 SuperMini / DevKitM: SDA 8, SCL 9; classic ESP32 DevKit: 21, 22).
const int SDA_PIN = 8;
const int SCL_PIN = 9;
/// One GY-87 straight on Wire (no multiplexer). Columns: id, bus, mux channel, MPU address,
/// gyro offsets, accel offsets (from i2cdevlib's IMU_Zero; 0 = keep the chip's own).
const SensorSlot SENSOR_TABLE[] = {
    {SENSOR_ID, 0, DIRECT, 0x68, {0, 0, 0}, {0, 0, 0}},
};
/// Number of rows in SENSOR_TABLE (ESP-NOW frames must fit a FORWARD: keep it at 4 or less).
const uint8_t SENSOR_COUNT = sizeof(SENSOR_TABLE) / sizeof(SENSOR_TABLE[0]);
/// One I2C controller, no TCA9548A.
const uint8_t BUS_COUNT = 1;
const bool BUS_HAS_MUX[BUS_COUNT] = {false};
/// I2C clock, Hz.
const uint32_t I2C_CLOCK_HZ = 400000;
/// DMP output rate, Hz (200 / (1 + n)).
const uint16_t DMP_RATE_HZ = 100;
/// Raw accel/gyro low-pass cut-off, Hz (0 = off).
const float RAW_LPF_CUTOFF_HZ = 0.0f;
/// Samples carry the settling flag this long after a DMP init, ms.
const uint32_t SETTLING_MS = 15000;
/// Sensor retry back-off after an I2C error, ms.
const uint32_t SENSOR_RETRY_MIN_MS = 500;
const uint32_t SENSOR_RETRY_MAX_MS = 8000;

// ---- Battery -------------------------------------------------------------------------------
/// ADC pin of the battery divider, or -1 when the board has none (BOARD_STATUS says unknown).
const int BATTERY_ADC_PIN = -1;
/// Battery voltage / ADC pin voltage (2.0 for two equal resistors).
const float BATTERY_DIVIDER = 2.0f;

// ---- Timing --------------------------------------------------------------------------------
/// HELLO period, ms (also at boot and after every reconnect).
const uint32_t HELLO_PERIOD_MS = 5000;
/// STATUS period, ms (also at once on a change).
const uint32_t STATUS_PERIOD_MS = 1000;
/// BOARD_STATUS period, ms.
const uint32_t BOARD_STATUS_PERIOD_MS = 1000;
/// A Wi-Fi attempt that has not associated (and got an address) in this time is abandoned, ms.
const uint32_t CONNECT_TIMEOUT_MS = 4000;
/// Wait before retrying after an access-point loss or a failed attempt, ms; doubles per
/// failed attempt up to RECONNECT_MAX_MS.
const uint32_t RECONNECT_MIN_MS = 500;
const uint32_t RECONNECT_MAX_MS = 8000;
/// ESP-NOW: this many failed deliveries in a row (about 0.2 s at 100 Hz) = the dongle is gone.
const uint32_t ESPNOW_LOST_AFTER = 20;

/// The values above, as the shared firmware takes them.
const FirmwareConfig FIRMWARE_CONFIG = {
    FIRMWARE_VERSION,
    SENSOR_TABLE,
    SENSOR_COUNT,
    BUS_HAS_MUX,
    BUS_COUNT,
    TCA9548A_DEFAULT_ADDRESS,
    I2C_CLOCK_HZ,
    {DMP_RATE_HZ, RAW_LPF_CUTOFF_HZ, SETTLING_MS, SENSOR_RETRY_MIN_MS, SENSOR_RETRY_MAX_MS},
    HELLO_PERIOD_MS,
    STATUS_PERIOD_MS,
};

/// The values above, as the board core takes them.
const BoardConfig BOARD_CONFIG = {
    TRANSPORT,
    WIFI_SSID,
    WIFI_PASSWORD,
    LOCAL_PORT,
    ESPNOW_CHANNEL,
    DONGLE_MAC,
    {CONNECT_TIMEOUT_MS, RECONNECT_MIN_MS, RECONNECT_MAX_MS},
    ESPNOW_LOST_AFTER,
    BOARD_STATUS_PERIOD_MS,
};

}  // namespace board
}  // namespace armcap

#endif
