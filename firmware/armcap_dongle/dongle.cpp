// Portable core of the ESP-NOW dongle (see dongle.h).
#include "dongle.h"

#include <stdio.h>
#include <string.h>

namespace armcap {

namespace {
const uint8_t DELIMITER = 0x00;
/// Longest LOG line the dongle composes.
const size_t LOG_LINE = 96;
/// "aa:bb:cc:dd:ee:ff" plus terminator.
const size_t MAC_TEXT = 18;
/// Host commands have msg_type >= this (wire spec).
const uint8_t FIRST_HOST_TYPE = 0x80;
/// PING and STREAM payload sizes.
const size_t PING_LEN = 4;
const size_t STREAM_LEN = 1;

void mac_text(const uint8_t* mac, char* out) {
  snprintf(out, MAC_TEXT, "%02x:%02x:%02x:%02x:%02x:%02x", mac[0], mac[1], mac[2], mac[3],
           mac[4], mac[5]);
}
}  // namespace

Dongle::Dongle()
    : cfg_(0), radio_(0), clock_(0), serial_(0), n_boards_(0), table_full_logged_(false),
      was_connected_(false), forward_samples_(true), last_hello_ms_(0), last_status_ms_(0) {
  memset(boards_, 0, sizeof boards_);
  memset(&counters_, 0, sizeof counters_);
}

void Dongle::begin(const DongleConfig& cfg, DongleRadio* radio, Clock* clock, Port* serial) {
  cfg_ = &cfg;
  radio_ = radio;
  clock_ = clock;
  serial_ = serial;
  radio->begin(cfg.channel);
  radio->disable_power_save();
  service_connection(clock->now_ms());
}

uint32_t Dongle::dropped_frames() const {
  return queue_.dropped_samples() + queue_.dropped_control();
}

void Dongle::loop() {
  const uint32_t now = clock_->now_ms();
  service_connection(now);
  read_host();
  take_packets();
  periodic(now);
  if (was_connected_) queue_.pump(*serial_);
}

// A host that (re)opens the port gets a separator, the dongle's HELLO, its status and MAC.
void Dongle::service_connection(uint32_t now_ms) {
  const bool up = serial_->connected();
  if (up && !was_connected_) {
    queue_.clear();
    queue_.push(&DELIMITER, 1, true);
    was_connected_ = true;
    send_hello();
    send_status(now_ms);
    uint8_t mac[MAC_LEN];
    radio_->own_mac(mac);
    log_mac(level::INFO, "dongle: put this MAC in DONGLE_MAC of every board:", mac);
    if (!radio_->power_save_off()) log(level::ERROR, "dongle: power save is on: packets will be missed");
  } else if (!up && was_connected_) {
    queue_.clear();
  }
  was_connected_ = up;
}

void Dongle::read_host() {
  for (int i = 0; i < MAX_RX_PER_LOOP; ++i) {
    const int b = serial_->read_byte();
    if (b < 0) break;
    if (host_reader_.feed(static_cast<uint8_t>(b))) {
      handle_host_frame(host_reader_.frame(), host_reader_.frame_len());
    }
  }
}

// Commands without an envelope are for the dongle itself; SEND_TO carries one for a board.
void Dongle::handle_host_frame(const uint8_t* f, size_t len) {
  FrameView v;
  if (!view_frame(f, len, v) || v.proto != PROTO_V1) return;
  ++counters_.host_frames;
  switch (v.type) {
    case msg::HELLO_REQ:
      send_hello();
      break;
    case msg::PING:
      if (v.payload_len != PING_LEN) break;
      build_pong(get_u32(v.payload), clock_->now_us(), scratch_);
      send(msg::PONG, scratch_, true);
      break;
    case msg::STREAM:
      if (v.payload_len == STREAM_LEN) forward_samples_ = v.payload[0] != 0;
      break;
    case msg::SEND_TO:
      route(v.payload, v.payload_len);
      break;
    default:
      log(level::WARN, "dongle: a board command needs a SEND_TO envelope naming the board");
      break;
  }
}

void Dongle::route(const uint8_t* payload, size_t len) {
  Envelope e;
  FrameView inner;
  const bool ok = parse_send_to(payload, len, e) && frame_crc_ok(e.frame, e.frame_len) &&
                  view_frame(e.frame, e.frame_len, inner) && inner.proto == PROTO_V1 &&
                  inner.type >= FIRST_HOST_TYPE && inner.type != msg::SEND_TO;
  if (!ok) {
    ++counters_.commands_refused;
    log(level::WARN, "dongle: SEND_TO with a bad inner frame dropped");
    return;
  }
  uint8_t wire[MAX_WIRE];
  const size_t n = frame_to_wire(e.frame, e.frame_len, wire);
  if (!same_mac(e.mac, BROADCAST_MAC)) {
    if (!find_or_add(e.mac)) log_mac(level::WARN, "dongle: board table full, sending anyway to", e.mac);
    send_to_board(e.mac, wire, n);
    return;
  }
  for (uint8_t i = 0; i < n_boards_; ++i) send_to_board(boards_[i].mac, wire, n);
}

bool Dongle::send_to_board(const uint8_t* mac, const uint8_t* wire, size_t n) {
  if (radio_->send(mac, wire, n)) {
    ++counters_.commands_routed;
    return true;
  }
  ++counters_.commands_refused;
  log_mac(level::WARN, "dongle: radio refused a command for", mac);
  return false;
}

BoardEntry* Dongle::find_or_add(const uint8_t* mac) {
  for (uint8_t i = 0; i < n_boards_; ++i) {
    if (same_mac(boards_[i].mac, mac)) return &boards_[i];
  }
  if (n_boards_ == MAX_BOARDS) {
    if (!table_full_logged_) log(level::WARN, "dongle: more boards than ESP-NOW peers");
    table_full_logged_ = true;
    return 0;
  }
  BoardEntry& b = boards_[n_boards_++];
  memset(&b, 0, sizeof b);
  memcpy(b.mac, mac, MAC_LEN);
  log_mac(level::INFO, "dongle: new board", mac);
  return &b;
}

void Dongle::take_packets() {
  RadioPacket pkt;
  for (int i = 0; i < MAX_PACKETS_PER_LOOP && radio_->receive(pkt); ++i) take_packet(pkt);
}

// A packet holds whole frames; each CRC-valid one is forwarded as it is. A frame cut off at
// the end of the packet is a framing error (FrameReader::reset counts it).
void Dongle::take_packet(const RadioPacket& pkt) {
  ++counters_.packets;
  BoardEntry* board = find_or_add(pkt.mac);
  if (board) {
    ++board->packets;
    board->last_rssi_dbm = pkt.rssi_dbm;
  }
  const ReaderStats before = radio_reader_.stats();
  for (uint16_t i = 0; i < pkt.len && i < sizeof pkt.data; ++i) {
    if (!radio_reader_.feed(pkt.data[i])) continue;
    forward(pkt, radio_reader_.frame(), radio_reader_.frame_len());
    if (board) ++board->frames;
  }
  radio_reader_.reset();
  const ReaderStats& after = radio_reader_.stats();
  const uint32_t bad = (after.framing_errors - before.framing_errors) +
                       (after.crc_errors - before.crc_errors);
  if (bad == 0) return;
  counters_.bad_frames += bad;
  if (board && board->bad_frames == 0) log_mac(level::WARN, "dongle: damaged frame from", pkt.mac);
  if (board) board->bad_frames += bad;
}

void Dongle::forward(const RadioPacket& pkt, const uint8_t* frame, size_t len) {
  if (!was_connected_) return;  // no host: nothing to forward to
  FrameView v;
  view_frame(frame, len, v);
  if (v.type == msg::SAMPLE && !forward_samples_) return;
  if (!build_forward(pkt.mac, pkt.rssi_dbm, pkt.rx_us, frame, len, scratch_)) {
    ++counters_.too_long;
    return;
  }
  ++counters_.forwarded;
  send(msg::FORWARD, scratch_, v.type != msg::SAMPLE);
}

void Dongle::periodic(uint32_t now_ms) {
  if (now_ms - last_hello_ms_ >= cfg_->hello_period_ms) send_hello();
  if (now_ms - last_status_ms_ >= cfg_->status_period_ms) send_status(now_ms);
}

void Dongle::send(uint8_t type, const Payload& p, bool control) {
  if (!was_connected_) return;
  uint8_t wire[MAX_WIRE];
  const size_t n = encoder_.encode(type, p.data(), p.size(), wire);
  if (n > 0) queue_.push(wire, n, control);
}

void Dongle::send_hello() {
  last_hello_ms_ = clock_->now_ms();
  Payload p;
  build_hello(cfg_->version, 0, 0, p);
  send(msg::HELLO, p, true);
}

void Dongle::send_status(uint32_t now_ms) {
  last_status_ms_ = now_ms;
  BoardStatus s;
  s.link = link_kind::DONGLE;
  s.battery_mv = BATTERY_UNKNOWN;
  s.rssi_dbm = RSSI_UNKNOWN;
  s.channel = cfg_->channel;
  s.reconnects = 0;
  s.uptime_ms = now_ms;
  s.dropped_frames = dropped_frames() + counters_.too_long + radio_->rx_overflows();
  Payload p;
  build_board_status(s, p);
  send(msg::BOARD_STATUS, p, true);
}

void Dongle::log(uint8_t lvl, const char* text) {
  Payload p;
  build_log(lvl, text, p);
  send(msg::LOG, p, true);
}

void Dongle::log_mac(uint8_t lvl, const char* what, const uint8_t* mac) {
  char m[MAC_TEXT];
  mac_text(mac, m);
  char line[LOG_LINE];
  snprintf(line, sizeof line, "%s %s", what, m);
  log(lvl, line);
}

}  // namespace armcap
