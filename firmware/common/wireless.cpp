// Wireless payload layouts (see wireless.h).
#include "wireless.h"

#include <string.h>

namespace armcap {

namespace {
/// Offsets shared by FORWARD and SEND_TO: layout byte, header length, MAC.
const size_t AT_LAYOUT = 0;
const size_t AT_HEADER_LEN = 1;
const size_t AT_MAC = 2;
/// FORWARD only: RSSI and receive time after the MAC.
const size_t AT_RSSI = AT_MAC + MAC_LEN;
const size_t AT_RX_US = AT_RSSI + 1;
/// BOARD_STATUS field offsets (layout 1).
const size_t BS_LINK = 1;
const size_t BS_BATTERY = 2;
const size_t BS_RSSI = 4;
const size_t BS_CHANNEL = 5;
const size_t BS_RECONNECTS = 6;
const size_t BS_UPTIME = 8;
const size_t BS_DROPPED = 12;

/// Checks common to both envelopes; fills mac/frame from the declared header length.
bool parse_envelope(const uint8_t* p, size_t len, size_t min_header, Envelope& out) {
  if (len <= AT_HEADER_LEN || p[AT_LAYOUT] < WIRELESS_LAYOUT_V1) return false;
  const size_t header = p[AT_HEADER_LEN];
  if (header < min_header || header > len || len - header < FRAME_OVERHEAD) return false;
  out.mac = p + AT_MAC;
  out.frame = p + header;
  out.frame_len = len - header;
  out.rssi_dbm = RSSI_UNKNOWN;
  out.rx_us = 0;
  return true;
}
}  // namespace

bool same_mac(const uint8_t* a, const uint8_t* b) { return memcmp(a, b, MAC_LEN) == 0; }

void build_board_status(const BoardStatus& s, Payload& p) {
  p.clear();
  p.u8(WIRELESS_LAYOUT_V1);
  p.u8(s.link);
  p.u16(s.battery_mv);
  p.u8(static_cast<uint8_t>(s.rssi_dbm));
  p.u8(s.channel);
  p.u16(s.reconnects);
  p.u32(s.uptime_ms);
  p.u32(s.dropped_frames);
}

bool build_forward(const uint8_t* mac, int8_t rssi_dbm, uint32_t rx_us, const uint8_t* frame,
                   size_t len, Payload& p) {
  p.clear();
  if (len < FRAME_OVERHEAD || len > MAX_FORWARDED_FRAME) return false;
  p.u8(WIRELESS_LAYOUT_V1);
  p.u8(static_cast<uint8_t>(FORWARD_HEADER_LEN));
  p.bytes(mac, MAC_LEN);
  p.u8(static_cast<uint8_t>(rssi_dbm));
  p.u32(rx_us);
  p.bytes(frame, len);
  return !p.overflow();
}

bool build_send_to(const uint8_t* mac, const uint8_t* frame, size_t len, Payload& p) {
  p.clear();
  if (len < FRAME_OVERHEAD || len > MAX_PAYLOAD - SEND_TO_HEADER_LEN) return false;
  p.u8(WIRELESS_LAYOUT_V1);
  p.u8(static_cast<uint8_t>(SEND_TO_HEADER_LEN));
  p.bytes(mac, MAC_LEN);
  p.bytes(frame, len);
  return !p.overflow();
}

bool parse_send_to(const uint8_t* payload, size_t len, Envelope& out) {
  return parse_envelope(payload, len, SEND_TO_HEADER_LEN, out);
}

bool parse_forward(const uint8_t* payload, size_t len, Envelope& out) {
  if (!parse_envelope(payload, len, FORWARD_HEADER_LEN, out)) return false;
  out.rssi_dbm = static_cast<int8_t>(payload[AT_RSSI]);
  out.rx_us = get_u32(payload + AT_RX_US);
  return true;
}

bool parse_board_status(const uint8_t* p, size_t len, BoardStatus& out) {
  if (len < BOARD_STATUS_LEN || p[AT_LAYOUT] < WIRELESS_LAYOUT_V1) return false;
  if (p[AT_LAYOUT] == WIRELESS_LAYOUT_V1 && len != BOARD_STATUS_LEN) return false;
  out.link = p[BS_LINK];
  out.battery_mv = get_u16(p + BS_BATTERY);
  out.rssi_dbm = static_cast<int8_t>(p[BS_RSSI]);
  out.channel = p[BS_CHANNEL];
  out.reconnects = get_u16(p + BS_RECONNECTS);
  out.uptime_ms = get_u32(p + BS_UPTIME);
  out.dropped_frames = get_u32(p + BS_DROPPED);
  return true;
}

}  // namespace armcap
