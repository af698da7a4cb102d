// Portable core of the ESP32 sensor board (see sender.h).
#include "sender.h"

#include <stdio.h>

namespace armcap {

namespace {
/// The board has one port: its packet link, carrying every field.
const int N_PORTS = 1;
const bool RAW_ALLOWED[N_PORTS] = {true};
/// Delivery-watch threshold until begin() installs the configured one.
const uint32_t DEFAULT_LOST_AFTER = 20;
}  // namespace

SensorBoard::SensorBoard()
    : cfg_(0), clock_(0), radio_(0), udp_(0), battery_(0), espnow_(DEFAULT_LOST_AFTER),
      last_status_ms_(0), down_since_ms_(0), status_due_(true), pending_level_(level::INFO) {
  pending_log_[0] = 0;
}

void SensorBoard::begin(const FirmwareConfig& fw, const BoardConfig& cfg, Clock* clock,
                        Radio* radio, UdpSocket* udp, PacketLink* espnow, Battery* battery,
                        TwoWire* const* wires) {
  cfg_ = &cfg;
  clock_ = clock;
  radio_ = radio;
  udp_ = udp;
  battery_ = battery;
  espnow_ = DeliveryWatch(cfg.espnow_lost_after);
  const uint32_t now = clock->now_ms();
  if (cfg.transport == link_kind::ESPNOW) {
    port_.begin(espnow, ESPNOW_MAX_PAYLOAD);
    if (!radio->start_espnow(cfg.espnow_channel, cfg.dongle_mac)) {
      snprintf(pending_log_, sizeof pending_log_, "espnow: start or add peer failed");
      pending_level_ = level::ERROR;
    }
    port_.set_connected(true);  // connectionless: frames go out from the first loop on
  } else {
    port_.begin(udp, UDP_MAX_DATAGRAM);
    wifi_.begin(cfg.reconnect, now);
  }
  Port* const ports[N_PORTS] = {&port_};
  firmware_.begin(fw, ports, RAW_ALLOWED, N_PORTS, wires);
  if (cfg.transport == link_kind::ESPNOW) enforce_power_save("ESP-NOW start");
  last_status_ms_ = now;
}

uint16_t SensorBoard::reconnects() const {
  return cfg_ && cfg_->transport == link_kind::ESPNOW ? espnow_.reconnects() : wifi_.reconnects();
}

void SensorBoard::loop() {
  const uint32_t now = clock_->now_ms();
  if (cfg_->transport == link_kind::ESPNOW) {
    supervise_espnow();
  } else {
    supervise_wifi(now);
  }
  firmware_.loop();  // commands, sensors, HELLO/STATUS, PONG; frames into port_
  emit_pending_log();
  // Queued after this pass's pump (so after the HELLO of a fresh link): leaves next pass.
  if (status_due_ || now - last_status_ms_ >= cfg_->board_status_period_ms) {
    send_board_status(now);
  }
  port_.flush();  // this pass's frames leave now: a PONG waits no longer than one pass
}

// Modem sleep costs 100-500 ms of latency and stalls every 1-2 s: it must be off whenever
// the link is up, and it is checked, not assumed (setSleep's result is not a readback).
void SensorBoard::enforce_power_save(const char* when) {
  radio_->disable_power_save();
  if (!radio_->power_save_off()) {
    snprintf(pending_log_, sizeof pending_log_,
             "radio: power save still on after %s: latency will suffer", when);
    pending_level_ = level::ERROR;
  }
}

// A line composed while the link was coming up goes out once the firmware has sent the
// link's HELLO (before that it would be dropped with the closed link).
void SensorBoard::emit_pending_log() {
  if (pending_log_[0] == 0 || !port_.connected()) return;
  firmware_.log(pending_level_, pending_log_);
  pending_log_[0] = 0;
}

void SensorBoard::link_came_up(uint32_t now_ms) {
  const bool socket_ok = udp_ && udp_->open(cfg_->local_port);
  port_.set_connected(true);  // the firmware sees a fresh connection: HELLO + STATUS
  enforce_power_save("connect");
  status_due_ = true;
  if (!socket_ok) {
    snprintf(pending_log_, sizeof pending_log_, "wifi: UDP socket on port %u did not open",
             static_cast<unsigned>(cfg_->local_port));
    pending_level_ = level::ERROR;
  }
  if (pending_log_[0] != 0) return;  // an error says more
  pending_level_ = level::INFO;
  if (wifi_.reconnects() > 0) {
    snprintf(pending_log_, sizeof pending_log_,
             "wifi: link back after %lu ms (reconnect %u, attempt %lu)",
             static_cast<unsigned long>(now_ms - down_since_ms_),
             static_cast<unsigned>(wifi_.reconnects()), static_cast<unsigned long>(wifi_.attempts()));
  } else {
    snprintf(pending_log_, sizeof pending_log_, "wifi: connected (attempt %lu)",
             static_cast<unsigned long>(wifi_.attempts()));
  }
}

void SensorBoard::supervise_wifi(uint32_t now_ms) {
  switch (wifi_.update(now_ms, radio_->associated())) {
    case WifiSupervisor::START:
      radio_->stop_station();
      radio_->start_station(cfg_->ssid, cfg_->password);
      break;
    case WifiSupervisor::CONNECTED:
      link_came_up(now_ms);
      break;
    case WifiSupervisor::LOST:
      down_since_ms_ = now_ms;
      port_.set_connected(false);
      break;
    case WifiSupervisor::GIVE_UP:
      radio_->stop_station();
      break;
    case WifiSupervisor::NONE:
      break;
  }
}

void SensorBoard::supervise_espnow() {
  uint32_t ok = 0, failed = 0;
  radio_->take_deliveries(ok, failed);
  const DeliveryWatch::Event e = espnow_.update(ok, failed);
  if (e == DeliveryWatch::BACK) {
    snprintf(pending_log_, sizeof pending_log_, "espnow: dongle answering again (reconnect %u)",
             static_cast<unsigned>(espnow_.reconnects()));
    pending_level_ = level::INFO;
    firmware_.send_hello_now();
    status_due_ = true;
  }
}

BoardStatus SensorBoard::board_status() {
  BoardStatus s;
  s.link = cfg_->transport;
  s.battery_mv = battery_ ? battery_->millivolts() : BATTERY_UNKNOWN;
  s.rssi_dbm = radio_->rssi_dbm();
  s.channel = radio_->channel();
  s.reconnects = reconnects();
  s.uptime_ms = clock_->now_ms();
  s.dropped_frames = port_.stats().frames_dropped + firmware_.dropped_frames();
  return s;
}

void SensorBoard::send_board_status(uint32_t now_ms) {
  last_status_ms_ = now_ms;
  status_due_ = false;
  if (!port_.connected()) return;
  if (!radio_->power_save_off()) enforce_power_save("a status check");
  build_board_status(board_status(), scratch_);
  firmware_.send_control(msg::BOARD_STATUS, scratch_);
}

}  // namespace armcap
