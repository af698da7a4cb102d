// armcap ESP-NOW dongle: an ESP32 on USB that receives the boards' frames by ESP-NOW and hands
// each to armcap in a FORWARD envelope (board MAC, RSSI, receive time); armcap's SEND_TO
// frames go to one board (or all). Channel and baud: config.h. Board package: esp32 by
// Espressif >= 3.0 (ESP-IDF 5: the receive callback carries the RSSI).
//
// This file owns only the hardware calls behind dongle_io.h (esp_now, the receive queue, the
// serial port) and setup()/loop(); the work is in dongle.cpp. Must not hold logic the host
// tests cannot reach.
#include <WiFi.h>
#include <armcap_common.h>
#include <esp_now.h>
#include <esp_wifi.h>

#include <atomic>

#include "config.h"
#include "dongle.h"

namespace {

using armcap::MAC_LEN;
using armcap::RadioPacket;
namespace cfg = armcap::dongle;

class ArduinoClock : public armcap::Clock {
 public:
  uint32_t now_ms() { return millis(); }
  uint32_t now_us() { return micros(); }
};

/// Received packets: the callback (Wi-Fi task) stamps and copies, the loop takes them.
const uint32_t RX_SLOTS = 32;
RadioPacket g_rx[RX_SLOTS];
std::atomic<uint32_t> g_rx_head(0);
std::atomic<uint32_t> g_rx_tail(0);
std::atomic<uint32_t> g_rx_overflows(0);

void on_received(const esp_now_recv_info_t* info, const uint8_t* data, int len) {
  const uint32_t now = micros();  // first thing: the receive time the host fits clocks with
  if (len <= 0 || static_cast<size_t>(len) > armcap::ESPNOW_MAX_PAYLOAD) return;
  const uint32_t head = g_rx_head.load();
  if (head - g_rx_tail.load() >= RX_SLOTS) {
    ++g_rx_overflows;
    return;
  }
  RadioPacket& p = g_rx[head % RX_SLOTS];
  memcpy(p.mac, info->src_addr, MAC_LEN);
  p.rssi_dbm = info->rx_ctrl ? static_cast<int8_t>(info->rx_ctrl->rssi) : armcap::RSSI_UNKNOWN;
  p.rx_us = now;
  p.len = static_cast<uint16_t>(len);
  memcpy(p.data, data, len);
  g_rx_head = head + 1;
}

class EspDongleRadio : public armcap::DongleRadio {
 public:
  bool begin(uint8_t channel) {
    WiFi.mode(WIFI_STA);
    WiFi.disconnect();
    esp_wifi_set_channel(channel, WIFI_SECOND_CHAN_NONE);
    channel_ = channel;
    if (esp_now_init() != ESP_OK) return false;
    return esp_now_register_recv_cb(on_received) == ESP_OK;
  }
  bool receive(RadioPacket& out) {
    const uint32_t tail = g_rx_tail.load();
    if (tail == g_rx_head.load()) return false;
    out = g_rx[tail % RX_SLOTS];
    g_rx_tail = tail + 1;
    return true;
  }
  bool send(const uint8_t* mac, const uint8_t* data, size_t len) {
    if (!esp_now_is_peer_exist(mac)) {
      esp_now_peer_info_t peer;
      memset(&peer, 0, sizeof peer);
      memcpy(peer.peer_addr, mac, MAC_LEN);
      peer.channel = channel_;
      peer.ifidx = WIFI_IF_STA;
      peer.encrypt = false;
      if (esp_now_add_peer(&peer) != ESP_OK) return false;
    }
    return esp_now_send(mac, data, len) == ESP_OK;
  }
  void disable_power_save() {
    WiFi.setSleep(false);
    esp_wifi_set_ps(WIFI_PS_NONE);
  }
  bool power_save_off() {
    wifi_ps_type_t ps;
    return esp_wifi_get_ps(&ps) == ESP_OK && ps == WIFI_PS_NONE;
  }
  uint32_t rx_overflows() { return g_rx_overflows.load(); }
  void own_mac(uint8_t* mac) { esp_wifi_get_mac(WIFI_IF_STA, mac); }

 private:
  uint8_t channel_ = 0;
};

/// The USB serial port (native CDC or a UART bridge): never writes more than fits.
class SerialPort : public armcap::Port {
 public:
  bool connected() { return static_cast<bool>(Serial); }
  size_t writable() {
    const int room = Serial.availableForWrite();
    return room > 0 ? static_cast<size_t>(room) : 0;
  }
  size_t write(const uint8_t* data, size_t len) { return Serial.write(data, len); }
  int read_byte() { return Serial.read(); }
};

ArduinoClock clock_;
EspDongleRadio radio;
SerialPort serial_port;
armcap::Dongle dongle;

}  // namespace

void setup() {
  Serial.setTxBufferSize(cfg::SERIAL_TX_BUFFER);
  Serial.begin(cfg::SERIAL_BAUD);
  dongle.begin(cfg::DONGLE_CONFIG, &radio, &clock_, &serial_port);
}

void loop() { dongle.loop(); }
