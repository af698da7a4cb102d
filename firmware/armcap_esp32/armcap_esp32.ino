// armcap ESP32 sensor board: one GY-87 (MPU6050 DMP + HMC5883L/QMC5883L) streaming the armcap
// frame protocol over Wi-Fi (UDP datagrams to the host) or ESP-NOW (to the armcap dongle).
// Network, pins and sensor id: config.h. Board package: esp32 by Espressif >= 3.0 (ESP-IDF 5).
//
// This file owns only the hardware calls behind board_io.h (WiFi, WiFiUDP, esp_now, the ADC)
// and setup()/loop(); the work is in sender.cpp and the armcap_common library (../common).
// Must not hold logic the host tests cannot reach: decisions belong in sender.cpp.
#include <WiFi.h>
#include <WiFiUdp.h>
#include <Wire.h>
#include <armcap_common.h>
#include <esp_idf_version.h>
#include <esp_now.h>
#include <esp_wifi.h>

#include <atomic>

#include "config.h"
#include "sender.h"

namespace {

using armcap::MAC_LEN;
using armcap::PacketLink;
namespace cfg = armcap::board;

class ArduinoClock : public armcap::Clock {
 public:
  uint32_t now_ms() { return millis(); }
  uint32_t now_us() { return micros(); }
};

// ESP-NOW callbacks run in the Wi-Fi task: they only count and copy; the loop takes the results.
std::atomic<uint32_t> g_delivered(0);
std::atomic<uint32_t> g_failed(0);
std::atomic<int> g_rx_rssi(armcap::RSSI_UNKNOWN);

/// Packets from the dongle (commands), single producer (callback) / single consumer (loop).
const uint32_t RX_SLOTS = 4;
struct RxSlot {
  size_t len;
  uint8_t data[armcap::ESPNOW_MAX_PAYLOAD];
};
RxSlot g_rx[RX_SLOTS];
std::atomic<uint32_t> g_rx_head(0);
std::atomic<uint32_t> g_rx_tail(0);

#if ESP_IDF_VERSION >= ESP_IDF_VERSION_VAL(5, 5, 0)
void on_sent(const wifi_tx_info_t*, esp_now_send_status_t status) {
#else
void on_sent(const uint8_t*, esp_now_send_status_t status) {
#endif
  if (status == ESP_NOW_SEND_SUCCESS) {
    ++g_delivered;
  } else {
    ++g_failed;
  }
}

void on_received(const esp_now_recv_info_t* info, const uint8_t* data, int len) {
  if (len <= 0 || static_cast<size_t>(len) > armcap::ESPNOW_MAX_PAYLOAD) return;
  const bool any = armcap::same_mac(cfg::DONGLE_MAC, armcap::BROADCAST_MAC);
  if (!any && !armcap::same_mac(info->src_addr, cfg::DONGLE_MAC)) return;  // not our dongle
  if (info->rx_ctrl) g_rx_rssi = info->rx_ctrl->rssi;
  const uint32_t head = g_rx_head.load();
  if (head - g_rx_tail.load() >= RX_SLOTS) return;  // full: the loop is behind, drop
  RxSlot& s = g_rx[head % RX_SLOTS];
  memcpy(s.data, data, len);
  s.len = static_cast<size_t>(len);
  g_rx_head = head + 1;
}

class EspRadio : public armcap::Radio {
 public:
  void start_station(const char* ssid, const char* password) {
    WiFi.mode(WIFI_STA);
    WiFi.setAutoReconnect(false);  // sender.cpp runs the reconnect state machine itself
    WiFi.begin(ssid, password);
  }
  void stop_station() { WiFi.disconnect(); }
  bool associated() { return WiFi.status() == WL_CONNECTED; }
  bool start_espnow(uint8_t channel, const uint8_t* peer_mac) {
    WiFi.mode(WIFI_STA);
    WiFi.disconnect();
    esp_wifi_set_channel(channel, WIFI_SECOND_CHAN_NONE);
    if (esp_now_init() != ESP_OK) return false;
    esp_now_register_send_cb(on_sent);
    esp_now_register_recv_cb(on_received);
    esp_now_peer_info_t peer;
    memset(&peer, 0, sizeof peer);
    memcpy(peer.peer_addr, peer_mac, MAC_LEN);
    peer.channel = channel;
    peer.ifidx = WIFI_IF_STA;
    peer.encrypt = false;
    return esp_now_add_peer(&peer) == ESP_OK;
  }
  // setSleep(false) alone is not enough to rely on: it returns false when the setting did not
  // change and only reaches the driver once the station is started; so set it directly too.
  void disable_power_save() {
    WiFi.setSleep(false);
    esp_wifi_set_ps(WIFI_PS_NONE);
  }
  bool power_save_off() {
    wifi_ps_type_t ps;
    return esp_wifi_get_ps(&ps) == ESP_OK && ps == WIFI_PS_NONE;
  }
  int8_t rssi_dbm() {
    if (cfg::TRANSPORT == armcap::link_kind::ESPNOW) return static_cast<int8_t>(g_rx_rssi.load());
    return WiFi.status() == WL_CONNECTED ? static_cast<int8_t>(WiFi.RSSI()) : armcap::RSSI_UNKNOWN;
  }
  uint8_t channel() {
    uint8_t primary = armcap::CHANNEL_UNKNOWN;
    wifi_second_chan_t second;
    return esp_wifi_get_channel(&primary, &second) == ESP_OK ? primary : armcap::CHANNEL_UNKNOWN;
  }
  void take_deliveries(uint32_t& ok, uint32_t& failed) {
    ok = g_delivered.exchange(0);
    failed = g_failed.exchange(0);
  }
};

class EspUdp : public armcap::UdpSocket {
 public:
  bool open(uint16_t local_port) {
    udp_.stop();
    host_.fromString(cfg::HOST_ADDRESS);
    return udp_.begin(local_port) == 1;
  }
  // WiFiUDP sends a datagram by itself at 1460 bytes; PacketPort never hands over more.
  SendResult send_packet(const uint8_t* data, size_t len) {
    if (!udp_.beginPacket(host_, cfg::HOST_PORT)) return FAILED;
    udp_.write(data, len);
    return udp_.endPacket() == 1 ? SENT : FAILED;
  }
  // Commands are taken from the configured host only.
  size_t receive_packet(uint8_t* buf, size_t cap) {
    const int n = udp_.parsePacket();
    if (n <= 0 || udp_.remoteIP() != host_) return 0;
    const int got = udp_.read(buf, cap);
    return got > 0 ? static_cast<size_t>(got) : 0;
  }

 private:
  WiFiUDP udp_;
  IPAddress host_;
};

class EspNowLink : public PacketLink {
 public:
  SendResult send_packet(const uint8_t* data, size_t len) {
    const esp_err_t e = esp_now_send(cfg::DONGLE_MAC, data, len);
    if (e == ESP_OK) return SENT;
    return e == ESP_ERR_ESPNOW_NO_MEM ? BUSY : FAILED;
  }
  size_t receive_packet(uint8_t* buf, size_t cap) {
    const uint32_t tail = g_rx_tail.load();
    if (tail == g_rx_head.load()) return 0;
    const RxSlot& s = g_rx[tail % RX_SLOTS];
    const size_t n = s.len < cap ? s.len : cap;
    memcpy(buf, s.data, n);
    g_rx_tail = tail + 1;
    return n;
  }
};

class AdcBattery : public armcap::Battery {
 public:
  uint16_t millivolts() {
    if (cfg::BATTERY_ADC_PIN < 0) return armcap::BATTERY_UNKNOWN;
    const float mv = analogReadMilliVolts(cfg::BATTERY_ADC_PIN) * cfg::BATTERY_DIVIDER;
    return static_cast<uint16_t>(mv + 0.5f);
  }
};

ArduinoClock clock_;
EspRadio radio;
EspUdp udp;
EspNowLink espnow;
AdcBattery battery;
armcap::SensorBoard board;

}  // namespace

void setup() {
  Wire.setPins(cfg::SDA_PIN, cfg::SCL_PIN);  // before Wire.begin() (called by the firmware)
  TwoWire* const wires[cfg::BUS_COUNT] = {&Wire};
  board.begin(cfg::FIRMWARE_CONFIG, cfg::BOARD_CONFIG, &clock_, &radio, &udp, &espnow, &battery,
              wires);
}

void loop() { board.loop(); }
