// What the portable core of the ESP32 sensor board needs from the hardware: the Wi-Fi/ESP-NOW
// radio, a UDP socket, a battery reading (the clock is clock.h, I2C the Arduino TwoWire API,
// the ESP-NOW packet link a PacketLink from packet_port.h).
//
// Owns these interfaces only. The Arduino-ESP32 glue (armcap_esp32.ino) implements them with
// WiFi, WiFiUDP, esp_now and analogReadMilliVolts; the host tests implement them with fakes
// (host/fake_radio.h). Must not include any ESP32 or Arduino header.
#ifndef ARMCAP_BOARD_IO_H
#define ARMCAP_BOARD_IO_H

#include <stddef.h>
#include <stdint.h>

#include "clock.h"
#include "packet_port.h"

namespace armcap {

/// The Wi-Fi radio in station mode, for either transport.
class Radio {
 public:
  virtual ~Radio() {}
  /// Start associating with an access point; returns at once (WiFi.mode(WIFI_STA),
  /// WiFi.setAutoReconnect(false), WiFi.begin(ssid, password)).
  virtual void start_station(const char* ssid, const char* password) = 0;
  /// Abandon the association or attempt (WiFi.disconnect()).
  virtual void stop_station() = 0;
  /// Associated with the access point and holding an address (WiFi.status() == WL_CONNECTED).
  virtual bool associated() = 0;
  /// Station up on `channel` without an access point, ESP-NOW started, `peer` added.
  virtual bool start_espnow(uint8_t channel, const uint8_t* peer_mac) = 0;
  /// Modem sleep off: WiFi.setSleep(false) and esp_wifi_set_ps(WIFI_PS_NONE).
  virtual void disable_power_save() = 0;
  /// True if the driver reports no power save (esp_wifi_get_ps() == WIFI_PS_NONE).
  virtual bool power_save_off() = 0;
  /// Access point RSSI (station) or RSSI of the last packet from the dongle (ESP-NOW), dBm;
  /// RSSI_UNKNOWN if none.
  virtual int8_t rssi_dbm() = 0;
  /// Current Wi-Fi channel, or CHANNEL_UNKNOWN.
  virtual uint8_t channel() = 0;
  /// ESP-NOW deliveries reported by the send callback since the last call (ACKed, failed).
  virtual void take_deliveries(uint32_t& ok, uint32_t& failed) = 0;
};

/// A UDP socket to the armcap host (WiFiUDP): datagrams out to the configured host address
/// and port, commands in from anyone.
class UdpSocket : public PacketLink {
 public:
  /// (Re)bind to `local_port` (the source port of every datagram); false on failure.
  virtual bool open(uint16_t local_port) = 0;
};

/// Battery voltage (ADC through a divider).
class Battery {
 public:
  virtual ~Battery() {}
  /// mV, or BATTERY_UNKNOWN when the board has no battery measurement.
  virtual uint16_t millivolts() = 0;
};

}  // namespace armcap

#endif
