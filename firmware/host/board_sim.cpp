// Simulated run of the ESP32 sensor board core in Wi-Fi UDP mode (sender.cpp + the shared
// firmware) against a fake GY-87, a fake access point that vanishes for a while, and a fake
// UDP socket; the host sends commands by UDP (from a file).
//
// Owns the scenario and its ground truth for tests/firmware/firmware_wireless.rs. Usage:
//   board_sim OUT_DIR COMMANDS_FILE
// Writes datagrams.bin (per datagram: u64 t_us, u8 power save off, u16 length, the bytes;
// little-endian) and truth.txt.
#include <stdio.h>

#include <string>
#include <vector>

#include "../armcap_esp32/config.h"
#include "Arduino.h"
#include "board_rig.h"
#include "fake_radio.h"
#include "sender.h"
#include "sim_io.h"

namespace {
namespace cfg = armcap::board;
const uint32_t SIM_MS = 26000;
/// The access point is gone in [from, to).
const uint32_t AP_DOWN_FROM_MS = 6000;
const uint32_t AP_DOWN_TO_MS = 15000;
/// The board's fake GY-87 turns about z at this rate, deg/s.
const double YAW_RATE_DPS = 25.0;
/// Battery the board reads, mV.
const uint16_t BATTERY_MV = 3812;
/// CPU time of one loop pass besides I2C, µs (ESP32-C3 at 160 MHz).
const uint64_t LOOP_CPU_US = 100;
const uint64_t US_PER_MS = 1000;
}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s OUT_DIR COMMANDS_FILE\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  const std::vector<TimedBytes> script = read_script(argv[2]);
  BoardRig rig(cfg::SENSOR_ID, YAW_RATE_DPS, cfg::FIRMWARE_CONFIG);
  FakeAccessPoint ap;
  ap.outage(AP_DOWN_FROM_MS * US_PER_MS, AP_DOWN_TO_MS * US_PER_MS);
  FakeStationRadio radio(&ap);
  FakeUdpSocket udp(&radio);
  FakeBattery battery(BATTERY_MV);
  HostClock clock;
  armcap::BoardConfig bc = cfg::BOARD_CONFIG;
  bc.transport = armcap::link_kind::WIFI_UDP;
  armcap::SensorBoard board;
  board.begin(rig.fw, bc, &clock, &radio, &udp, 0, &battery, rig.wires);

  size_t next = 0;
  while (millis() < SIM_MS) {
    while (next < script.size() && script[next].t_ms <= millis()) udp.inbox.push_back(script[next++].bytes);
    board.loop();
    host::advance_us(LOOP_CPU_US);
  }

  std::vector<uint8_t> out;
  uint32_t ps_on = 0;
  for (size_t i = 0; i < udp.sent.size(); ++i) {
    const FakeUdpSocket::Datagram& d = udp.sent[i];
    put_le(out, d.t_us, 8);
    put_le(out, d.ps_off ? 1 : 0, 1);
    put_le(out, d.bytes.size(), 2);
    out.insert(out.end(), d.bytes.begin(), d.bytes.end());
    ps_on += d.ps_off ? 0 : 1;
  }
  if (!save_file(dir + "/datagrams.bin", out)) return 2;
  FILE* t = fopen((dir + "/truth.txt").c_str(), "w");
  if (!t) return 2;
  fprintf(t, "sim_ms %u\nap_down_ms %u %u\n", SIM_MS, AP_DOWN_FROM_MS, AP_DOWN_TO_MS);
  fprintf(t, "connect_timeout_ms %u\nreconnect_ms %u %u\n", bc.reconnect.connect_timeout_ms,
          bc.reconnect.backoff_min_ms, bc.reconnect.backoff_max_ms);
  fprintf(t, "associate_ms %u\n", static_cast<unsigned>(FakeStationRadio::ASSOCIATE_US / US_PER_MS));
  fprintf(t, "hello_period_ms %u\nboard_status_period_ms %u\n", rig.fw.hello_period_ms,
          bc.board_status_period_ms);
  fprintf(t, "station_starts_ms");
  for (size_t i = 0; i < radio.start_times_ms.size(); ++i) fprintf(t, " %u", radio.start_times_ms[i]);
  fprintf(t, "\npower_save_disable_calls %u\nsocket_opens %u\n", radio.disable_calls, udp.opens);
  fprintf(t, "datagrams %u\ndatagrams_with_power_save_on %u\n",
          static_cast<unsigned>(udp.sent.size()), ps_on);
  fprintf(t, "packets %u\nsensor_id %u\nbattery_mv %u\n", rig.mpu.packets_made, cfg::SENSOR_ID,
          BATTERY_MV);
  fprintf(t, "ap_rssi_dbm %d\nap_channel %u\nmax_datagram %u\n", ap.rssi_dbm, ap.channel,
          static_cast<unsigned>(armcap::UDP_MAX_DATAGRAM));
  fprintf(t, "yaw_rate_mdps %u\n", static_cast<unsigned>(YAW_RATE_DPS * 1000));
  fclose(t);
  return 0;
}
