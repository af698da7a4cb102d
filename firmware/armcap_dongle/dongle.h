// Portable core of the armcap ESP-NOW dongle: boards' frames in by radio, FORWARD envelopes
// out on the serial port; host commands in, routed to one board (SEND_TO) or answered here.
//
// Owns board tagging (MAC, RSSI, receive time), the board table, command routing, the
// dongle's own HELLO / BOARD_STATUS / PONG / LOG, and never blocking on the serial port
// (OutQueue: FORWARDs of samples are dropped first, and every frame takes a link_seq, so the
// host counts the loss). Must not change a board's frame: it is forwarded byte for byte,
// CRC included. Must not include ESP32 headers (the hardware is behind dongle_io.h).
#ifndef ARMCAP_DONGLE_H
#define ARMCAP_DONGLE_H

#include <stddef.h>
#include <stdint.h>

#include "clock.h"
#include "dongle_io.h"
#include "frame_encoder.h"
#include "frame_reader.h"
#include "out_queue.h"
#include "wireless.h"

namespace armcap {

/// How the dongle is set up (from config.h).
struct DongleConfig {
  const char* version;        ///< firmware name and version sent in HELLO
  uint8_t channel;            ///< Wi-Fi channel shared with the boards
  uint32_t hello_period_ms;   ///< HELLO period, ms
  uint32_t status_period_ms;  ///< BOARD_STATUS period, ms
};

/// What the dongle knows about one board.
struct BoardEntry {
  uint8_t mac[MAC_LEN];
  uint32_t packets;     ///< radio packets received
  uint32_t frames;      ///< frames forwarded
  uint32_t bad_frames;  ///< frames that failed COBS/CRC (never forwarded)
  int8_t last_rssi_dbm;
};

/// Dongle counters, cumulative since boot.
struct DongleCounters {
  uint32_t packets;           ///< radio packets received
  uint32_t forwarded;         ///< FORWARD frames queued for the host
  uint32_t bad_frames;        ///< board frames that failed COBS/CRC
  uint32_t too_long;          ///< board frames longer than MAX_FORWARDED_FRAME
  uint32_t commands_routed;   ///< SEND_TO frames handed to the radio (one per board)
  uint32_t commands_refused;  ///< SEND_TO that could not be sent (bad inner frame, radio)
  uint32_t host_frames;       ///< valid frames from the host
};

/// The dongle: call begin() once, then loop() forever.
class Dongle {
 public:
  /// ESP-NOW allows about 20 unencrypted peers.
  static const uint8_t MAX_BOARDS = 20;
  /// Radio packets taken per loop (keeps a loop pass short under a burst).
  static const int MAX_PACKETS_PER_LOOP = 16;
  /// Host bytes read per loop.
  static const int MAX_RX_PER_LOOP = 256;

  Dongle();
  void begin(const DongleConfig& cfg, DongleRadio* radio, Clock* clock, Port* serial);
  void loop();
  const DongleCounters& counters() const { return counters_; }
  uint8_t board_count() const { return n_boards_; }
  const BoardEntry& board(uint8_t i) const { return boards_[i]; }
  /// Frames the serial queue dropped (the host was not reading).
  uint32_t dropped_frames() const;

 private:
  void service_connection(uint32_t now_ms);
  void read_host();
  void handle_host_frame(const uint8_t* f, size_t len);
  void route(const uint8_t* payload, size_t len);
  bool send_to_board(const uint8_t* mac, const uint8_t* wire, size_t n);
  void take_packets();
  void take_packet(const RadioPacket& pkt);
  void forward(const RadioPacket& pkt, const uint8_t* frame, size_t len);
  BoardEntry* find_or_add(const uint8_t* mac);
  void periodic(uint32_t now_ms);
  void send(uint8_t type, const Payload& p, bool control);
  void send_hello();
  void send_status(uint32_t now_ms);
  void log(uint8_t lvl, const char* text);
  void log_mac(uint8_t lvl, const char* what, const uint8_t* mac);

  const DongleConfig* cfg_;
  DongleRadio* radio_;
  Clock* clock_;
  Port* serial_;
  FrameEncoder encoder_;
  OutQueue queue_;
  FrameReader host_reader_;
  FrameReader radio_reader_;
  BoardEntry boards_[MAX_BOARDS];
  uint8_t n_boards_;
  bool table_full_logged_;
  bool was_connected_;
  bool forward_samples_;
  uint32_t last_hello_ms_;
  uint32_t last_status_ms_;
  DongleCounters counters_;
  Payload scratch_;
};

}  // namespace armcap

#endif
