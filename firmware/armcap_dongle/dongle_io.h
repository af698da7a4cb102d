// What the portable core of the ESP-NOW dongle needs from the hardware: the ESP-NOW radio
// (packets in with sender MAC, RSSI and receive time; packets out to one board). The clock is
// clock.h, the serial port to the host a Port (out_queue.h).
//
// Owns these interfaces only. The Arduino-ESP32 glue (armcap_dongle.ino) implements them with
// esp_now and a receive queue filled by the receive callback; host tests use fakes
// (host/fake_radio.h). Must not include any ESP32 or Arduino header.
#ifndef ARMCAP_DONGLE_IO_H
#define ARMCAP_DONGLE_IO_H

#include <stddef.h>
#include <stdint.h>

#include "wireless.h"

namespace armcap {

/// One ESP-NOW packet as received.
struct RadioPacket {
  uint8_t mac[MAC_LEN];                ///< sender address
  int8_t rssi_dbm;                     ///< signal strength of this packet, or RSSI_UNKNOWN
  uint32_t rx_us;                      ///< dongle micros() in the receive callback
  uint16_t len;                        ///< bytes in `data`
  uint8_t data[ESPNOW_MAX_PAYLOAD];
};

/// The dongle's ESP-NOW radio.
class DongleRadio {
 public:
  virtual ~DongleRadio() {}
  /// Station mode on `channel`, ESP-NOW started, receive callback registered.
  virtual bool begin(uint8_t channel) = 0;
  /// Take the next received packet from the receive queue; false if there is none.
  virtual bool receive(RadioPacket& out) = 0;
  /// Send `len` bytes to board `mac` (added as a peer if needed); false if refused.
  virtual bool send(const uint8_t* mac, const uint8_t* data, size_t len) = 0;
  /// Modem sleep off (esp_wifi_set_ps(WIFI_PS_NONE)): a sleeping dongle misses packets.
  virtual void disable_power_save() = 0;
  /// True if the driver reports no power save.
  virtual bool power_save_off() = 0;
  /// Packets the receive queue had to drop because the core did not take them in time.
  virtual uint32_t rx_overflows() = 0;
  /// The dongle's own MAC address (what boards put in DONGLE_MAC).
  virtual void own_mac(uint8_t* mac) = 0;
};

}  // namespace armcap

#endif
