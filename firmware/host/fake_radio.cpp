// Simulated radios (see fake_radio.h).
#include "fake_radio.h"

#include <string.h>

#include "Arduino.h"

namespace {
/// ESP-NOW at its default 1 Mbit/s: 8 µs per byte, plus preamble, MAC header and ACK.
const uint64_t AIR_US_PER_BYTE = 8;
const uint64_t AIR_OVERHEAD_US = 400;
/// The fake dongle's own address.
const uint8_t DONGLE_MAC[armcap::MAC_LEN] = {0x34, 0x85, 0x18, 0x00, 0xD0, 0x01};
const uint64_t US_PER_MS = 1000;
}  // namespace

uint32_t HostClock::now_ms() { return millis(); }
uint32_t HostClock::now_us() { return micros(); }

void FakeAccessPoint::outage(uint64_t from_us, uint64_t to_us) {
  from_.push_back(from_us);
  to_.push_back(to_us);
}

bool FakeAccessPoint::up() const {
  const uint64_t now = host::now_us();
  for (size_t i = 0; i < from_.size(); ++i) {
    if (now >= from_[i] && now < to_[i]) return false;
  }
  return true;
}

uint64_t FakeAir::air_time_us(size_t len) { return AIR_OVERHEAD_US + AIR_US_PER_BYTE * len; }

FakeEspNowLink* FakeAir::board(const uint8_t* mac) {
  for (size_t i = 0; i < boards_.size(); ++i) {
    if (armcap::same_mac(boards_[i]->mac, mac)) return boards_[i];
  }
  return 0;
}

void FakeAir::put_on_air(AirPacket& p, size_t len) {
  p.sent_us = host::now_us();
  const uint64_t start = p.sent_us > channel_free_us_ ? p.sent_us : channel_free_us_;
  p.arrives_us = start + air_time_us(len);
  channel_free_us_ = p.arrives_us;
}

bool FakeAir::send_to_dongle(FakeEspNowLink* from, const uint8_t* data, size_t len) {
  AirPacket p;
  put_on_air(p, len);
  p.to_dongle = true;
  memcpy(p.mac, from->mac, armcap::MAC_LEN);
  p.rssi_dbm = from->rssi_dbm;
  p.delivered = false;
  p.bytes.assign(data, data + len);
  log.push_back(p);
  in_flight_.push_back(log.size() - 1);
  return true;
}

bool FakeAir::send_to_board(const uint8_t* mac, const uint8_t* data, size_t len) {
  FakeEspNowLink* b = board(mac);
  if (!b) return false;
  AirPacket p;
  put_on_air(p, len);
  p.to_dongle = false;
  memcpy(p.mac, mac, armcap::MAC_LEN);
  p.rssi_dbm = b->rssi_dbm;
  p.delivered = false;
  p.bytes.assign(data, data + len);
  log.push_back(p);
  in_flight_.push_back(log.size() - 1);
  return true;
}

// Packets arrive in send order once their air time has passed; a board out of range loses
// the packet (and, sending, learns it from a failed delivery).
void FakeAir::deliver_due() {
  const uint64_t now = host::now_us();
  while (!in_flight_.empty() && log[in_flight_.front()].arrives_us <= now) {
    AirPacket& p = log[in_flight_.front()];
    in_flight_.pop_front();
    FakeEspNowLink* b = board(p.mac);
    const bool reachable = b && b->in_range();
    p.delivered = reachable;
    if (p.to_dongle && b) {
      if (b->in_flight > 0) --b->in_flight;
      if (reachable) {
        ++b->ok;
      } else {
        ++b->failed;
      }
    }
    if (!reachable) continue;
    if (p.to_dongle) {
      armcap::RadioPacket r;
      memcpy(r.mac, p.mac, armcap::MAC_LEN);
      r.rssi_dbm = p.rssi_dbm;
      r.rx_us = static_cast<uint32_t>(p.arrives_us);
      r.len = static_cast<uint16_t>(p.bytes.size());
      memcpy(r.data, p.bytes.data(), p.bytes.size());
      dongle_rx_.push_back(r);
    } else {
      b->inbox.push_back(p.bytes);
      b->last_rx_rssi = p.rssi_dbm;
    }
  }
}

bool FakeAir::take_for_dongle(armcap::RadioPacket& out) {
  deliver_due();
  if (dongle_rx_.empty()) return false;
  out = dongle_rx_.front();
  dongle_rx_.pop_front();
  return true;
}

FakeEspNowLink::FakeEspNowLink(FakeAir* air, const uint8_t* m, int8_t rssi)
    : rssi_dbm(rssi), ok(0), failed(0), in_flight(0), last_rx_rssi(armcap::RSSI_UNKNOWN),
      air_(air), gone_from_(0), gone_to_(0) {
  memcpy(mac, m, armcap::MAC_LEN);
}

void FakeEspNowLink::out_of_range(uint64_t from_us, uint64_t to_us) {
  gone_from_ = from_us;
  gone_to_ = to_us;
}

bool FakeEspNowLink::in_range() const {
  const uint64_t now = host::now_us();
  return !(now >= gone_from_ && now < gone_to_);
}

armcap::PacketLink::SendResult FakeEspNowLink::send_packet(const uint8_t* data, size_t len) {
  air_->deliver_due();
  if (len > armcap::ESPNOW_MAX_PAYLOAD) return FAILED;  // esp_now_send: ESP_ERR_ESPNOW_ARG
  if (in_flight >= MAX_IN_FLIGHT) return BUSY;          // ESP_ERR_ESPNOW_NO_MEM
  ++in_flight;
  air_->send_to_dongle(this, data, len);
  return SENT;
}

size_t FakeEspNowLink::receive_packet(uint8_t* buf, size_t cap) {
  air_->deliver_due();
  if (inbox.empty()) return 0;
  const std::vector<uint8_t> p = inbox.front();
  inbox.pop_front();
  const size_t n = p.size() < cap ? p.size() : cap;
  memcpy(buf, p.data(), n);
  return n;
}

void FakeStationRadio::start_station(const char*, const char*) {
  started_ = true;
  started_us_ = host::now_us();
  ps_none_ = false;  // a fresh start comes up in modem sleep
  ++station_starts;
  start_times_ms.push_back(millis());
}

void FakeStationRadio::stop_station() { started_ = false; }

bool FakeStationRadio::associated() {
  if (!started_ || !ap->up()) {
    if (started_ && !ap->up()) started_us_ = host::now_us();  // association starts over
    return false;
  }
  return host::now_us() >= started_us_ + ASSOCIATE_US;
}

bool FakeStationRadio::start_espnow(uint8_t, const uint8_t*) {
  started_ = true;
  ps_none_ = false;
  return true;
}

void FakeStationRadio::disable_power_save() {
  ++disable_calls;
  ps_none_ = true;
}

int8_t FakeStationRadio::rssi_dbm() {
  if (espnow) return espnow->last_rx_rssi;
  return associated() ? ap->rssi_dbm : armcap::RSSI_UNKNOWN;
}

uint8_t FakeStationRadio::channel() { return associated() || espnow ? ap->channel : 0; }

void FakeStationRadio::take_deliveries(uint32_t& ok, uint32_t& failed) {
  ok = failed = 0;
  if (!espnow) return;
  ok = espnow->ok;
  failed = espnow->failed;
  espnow->ok = espnow->failed = 0;
}

bool FakeUdpSocket::open(uint16_t) {
  open_ = true;
  ++opens;
  return true;
}

armcap::PacketLink::SendResult FakeUdpSocket::send_packet(const uint8_t* data, size_t len) {
  if (!open_ || !radio_->associated() || len > armcap::UDP_MAX_DATAGRAM) return FAILED;
  Datagram d;
  d.t_us = host::now_us();
  d.ps_off = radio_->power_save_off();
  d.bytes.assign(data, data + len);
  sent.push_back(d);
  return SENT;
}

size_t FakeUdpSocket::receive_packet(uint8_t* buf, size_t cap) {
  if (inbox.empty() || !radio_->associated()) return 0;
  const std::vector<uint8_t> p = inbox.front();
  inbox.pop_front();
  const size_t n = p.size() < cap ? p.size() : cap;
  memcpy(buf, p.data(), n);
  return n;
}

bool FakeDongleRadio::begin(uint8_t) {
  started_ = true;
  ps_none_ = false;  // as a fresh Wi-Fi start
  return true;
}

bool FakeDongleRadio::receive(armcap::RadioPacket& out) { return started_ && air_->take_for_dongle(out); }

bool FakeDongleRadio::send(const uint8_t* mac, const uint8_t* data, size_t len) {
  if (!started_ || len > armcap::ESPNOW_MAX_PAYLOAD) return false;
  return air_->send_to_board(mac, data, len);
}

void FakeDongleRadio::own_mac(uint8_t* mac) { memcpy(mac, DONGLE_MAC, armcap::MAC_LEN); }

size_t FakeHostPort::write(const uint8_t* data, size_t len) {
  received.insert(received.end(), data, data + len);
  return len;
}

int FakeHostPort::read_byte() {
  if (rx.empty()) return -1;
  const int b = rx.front();
  rx.pop_front();
  return b;
}
