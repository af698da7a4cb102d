// Portable core of the armcap ESP32 sensor board: the shared sensor firmware on a wireless
// link (Wi-Fi UDP datagrams to the host, or ESP-NOW packets to the dongle).
//
// Owns the link side: the reconnect state machine and power save (off, checked), packing
// frames into packets once per loop, BOARD_STATUS (battery, RSSI, reconnects, uptime,
// dropped frames), HELLO after a link comes back. The sample loop, sequence numbers,
// timestamps, HELLO every 5 s, STATUS and PING/PONG are the shared Firmware's. Must not
// include ESP32 headers: the hardware is behind board_io.h, so host tests run it with fakes.
#ifndef ARMCAP_SENDER_H
#define ARMCAP_SENDER_H

#include <stdint.h>

#include "board_io.h"
#include "firmware.h"
#include "link_supervisor.h"
#include "packet_port.h"
#include "wireless.h"

namespace armcap {

/// How the board is set up (from config.h).
struct BoardConfig {
  uint8_t transport;               ///< link_kind::WIFI_UDP or link_kind::ESPNOW
  const char* ssid;                ///< Wi-Fi network (UDP)
  const char* password;            ///< Wi-Fi password (UDP)
  uint16_t local_port;             ///< UDP port the board sends from and listens on
  uint8_t espnow_channel;          ///< Wi-Fi channel shared with the dongle (ESP-NOW)
  const uint8_t* dongle_mac;       ///< the dongle (ESP-NOW); BROADCAST_MAC = no ACKs
  ReconnectSettings reconnect;     ///< Wi-Fi attempt timeout and back-off
  uint32_t espnow_lost_after;      ///< failed deliveries in a row that count as a lost link
  uint32_t board_status_period_ms; ///< BOARD_STATUS period, ms
};

/// The board: call begin() once, then loop() forever.
class SensorBoard {
 public:
  SensorBoard();
  /// Bind everything (all objects must outlive the board) and start the radio and sensors.
  /// `udp` is used with WIFI_UDP, `espnow` with ESPNOW (the other may be NULL).
  void begin(const FirmwareConfig& fw, const BoardConfig& cfg, Clock* clock, Radio* radio,
             UdpSocket* udp, PacketLink* espnow, Battery* battery, TwoWire* const* wires);
  /// One pass: link supervision, firmware loop, BOARD_STATUS when due, packets out.
  void loop();
  /// What the next BOARD_STATUS will say.
  BoardStatus board_status();
  /// The link as the firmware sees it (up = frames are being sent).
  bool link_up() { return port_.connected(); }
  const PacketStats& packet_stats() const { return port_.stats(); }
  uint16_t reconnects() const;

 private:
  void supervise_wifi(uint32_t now_ms);
  void supervise_espnow();
  void link_came_up(uint32_t now_ms);
  void enforce_power_save(const char* when);
  void send_board_status(uint32_t now_ms);
  void emit_pending_log();

  /// Longest LOG line the board composes itself.
  static const size_t LOG_LINE = 96;

  const BoardConfig* cfg_;
  Clock* clock_;
  Radio* radio_;
  UdpSocket* udp_;
  Battery* battery_;
  Firmware firmware_;
  PacketPort port_;
  WifiSupervisor wifi_;
  DeliveryWatch espnow_;
  uint32_t last_status_ms_;
  uint32_t down_since_ms_;
  bool status_due_;
  char pending_log_[LOG_LINE];
  uint8_t pending_level_;
  Payload scratch_;
};

}  // namespace armcap

#endif
