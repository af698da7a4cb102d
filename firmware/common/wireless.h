// Wireless additions to the armcap frame protocol: BOARD_STATUS, the dongle's FORWARD envelope
// and the host's SEND_TO envelope (docs/PROTOCOLS.md, "Wireless boards").
//
// Owns the byte layout of those three payloads and the radio size limits they are built
// around. Every payload starts with a layout byte; a later layout only appends fields (and
// FORWARD/SEND_TO say where their inner frame starts), so old readers keep working.
// Plain C++11 without Arduino headers. Must not touch radios, clocks or ports.
#ifndef ARMCAP_WIRELESS_H
#define ARMCAP_WIRELESS_H

#include <stddef.h>
#include <stdint.h>

#include "frame_encoder.h"

namespace armcap {

/// Bytes of a radio (MAC) address.
const size_t MAC_LEN = 6;
/// SEND_TO to this address goes to every board the dongle has heard.
const uint8_t BROADCAST_MAC[MAC_LEN] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
/// RSSI byte when the signal strength is not known.
const int8_t RSSI_UNKNOWN = 127;
/// Battery field when there is no battery measurement.
const uint16_t BATTERY_UNKNOWN = 0xFFFF;
/// Wi-Fi channel field when not known.
const uint8_t CHANNEL_UNKNOWN = 0;

/// Largest ESP-NOW payload (ESP-NOW v1), bytes.
const size_t ESPNOW_MAX_PAYLOAD = 250;
/// Largest UDP datagram a board sends, bytes: Arduino-ESP32's WiFiUDP buffers 1460 bytes and
/// sends a datagram by itself when a write fills them (which would cut a frame in two), and
/// 1460 also fits one 1500-byte Wi-Fi frame without IP fragmentation (1472 would).
const size_t UDP_MAX_DATAGRAM = 1460;

/// BOARD_STATUS `link` values: how the device that sends it talks to the host.
namespace link_kind {
const uint8_t SERIAL_PORT = 0;  ///< wired serial (USB/UART)
const uint8_t WIFI_UDP = 1;     ///< board on Wi-Fi, frames in UDP datagrams
const uint8_t ESPNOW = 2;       ///< board sending by ESP-NOW to a dongle
const uint8_t DONGLE = 3;       ///< the ESP-NOW dongle itself
}  // namespace link_kind

/// Layout version of the three payloads below.
const uint8_t WIRELESS_LAYOUT_V1 = 1;
/// BOARD_STATUS payload length in layout 1.
const size_t BOARD_STATUS_LEN = 16;
/// FORWARD header length in layout 1 (offset of the inner frame).
const size_t FORWARD_HEADER_LEN = 13;
/// SEND_TO header length in layout 1 (offset of the inner frame).
const size_t SEND_TO_HEADER_LEN = 8;
/// Largest board frame (decoded) a FORWARD can carry: a board on ESP-NOW keeps its frames
/// within this, so the dongle can always wrap them.
const size_t MAX_FORWARDED_FRAME = MAX_PAYLOAD - FORWARD_HEADER_LEN;

/// What a BOARD_STATUS says.
struct BoardStatus {
  uint8_t link;             ///< link_kind
  uint16_t battery_mv;      ///< battery voltage, mV, or BATTERY_UNKNOWN
  int8_t rssi_dbm;          ///< Wi-Fi AP RSSI (UDP) or last packet from the dongle, or RSSI_UNKNOWN
  uint8_t channel;          ///< Wi-Fi channel 1..14, or CHANNEL_UNKNOWN
  uint16_t reconnects;      ///< times the link came back after a loss, since boot (saturates)
  uint32_t uptime_ms;       ///< device millis()
  uint32_t dropped_frames;  ///< frames the device could not send, since boot
};

/// BOARD_STATUS payload (layout 1, BOARD_STATUS_LEN bytes).
void build_board_status(const BoardStatus& s, Payload& p);

/// FORWARD payload: `frame` (a board's complete decoded frame) from `mac`, received with
/// `rssi_dbm` at dongle time `rx_us`. False (payload cleared) if the frame is longer than
/// MAX_FORWARDED_FRAME or shorter than FRAME_OVERHEAD.
bool build_forward(const uint8_t* mac, int8_t rssi_dbm, uint32_t rx_us, const uint8_t* frame,
                   size_t len, Payload& p);

/// SEND_TO payload: `frame` (a complete decoded host command frame) for board `mac`
/// (BROADCAST_MAC = every board). False (payload cleared) if it does not fit.
bool build_send_to(const uint8_t* mac, const uint8_t* frame, size_t len, Payload& p);

/// A parsed envelope: which board, and where its inner frame is.
struct Envelope {
  const uint8_t* mac;    ///< MAC_LEN bytes inside the payload
  const uint8_t* frame;  ///< inner decoded frame inside the payload
  size_t frame_len;
  int8_t rssi_dbm;       ///< FORWARD only
  uint32_t rx_us;        ///< FORWARD only
};

/// Parse a SEND_TO payload (any layout >= 1 whose header fits). False if malformed.
bool parse_send_to(const uint8_t* payload, size_t len, Envelope& out);
/// Parse a FORWARD payload (any layout >= 1 whose header fits). False if malformed.
bool parse_forward(const uint8_t* payload, size_t len, Envelope& out);
/// Parse a BOARD_STATUS payload (layout 1 exact length; later layouts may be longer).
bool parse_board_status(const uint8_t* payload, size_t len, BoardStatus& out);

/// True if the two MAC addresses are equal.
bool same_mac(const uint8_t* a, const uint8_t* b);

}  // namespace armcap

#endif
