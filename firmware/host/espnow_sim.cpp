// Simulated run of three ESP32 sensor boards in ESP-NOW mode and the dongle (sender.cpp,
// dongle.cpp, the shared firmware) on a fake air; one board goes out of range for a while;
// the host talks to the dongle's serial port (commands from a file).
//
// Owns the scenario and its ground truth for tests/firmware/firmware_wireless.rs. Usage:
//   espnow_sim OUT_DIR COMMANDS_FILE
// Writes serial.bin (what the host read from the dongle), air.bin (per ESP-NOW packet: u64
// sent_us, u8 to_dongle, u8 delivered, 6-byte board MAC, i8 RSSI, u16 length, the bytes;
// little-endian) and truth.txt.
#include <stdio.h>

#include <string>
#include <vector>

#include "../armcap_dongle/config.h"
#include "../armcap_esp32/config.h"
#include "Arduino.h"
#include "board_rig.h"
#include "fake_radio.h"
#include "sender.h"
#include "sim_io.h"

namespace {
const uint32_t SIM_MS = 12000;
const int N_BOARDS = 3;
/// Board i: sensor id i, this MAC (last byte i + 1), RSSI and yaw rate.
const uint8_t MAC_PREFIX[armcap::MAC_LEN - 1] = {0x24, 0x6f, 0x28, 0x00, 0x00};
const int8_t RSSI_DBM[N_BOARDS] = {-45, -60, -75};
const double YAW_RATE_DPS[N_BOARDS] = {10.0, 20.0, 30.0};
/// Board 1 is out of the dongle's range in [from, to).
const int AWAY_BOARD = 1;
const uint32_t AWAY_FROM_MS = 5000;
const uint32_t AWAY_TO_MS = 8000;
/// The dongle's MAC, as the boards are configured (unicast: ACKs and link-loss detection).
const uint8_t DONGLE_MAC[armcap::MAC_LEN] = {0x34, 0x85, 0x18, 0x00, 0xD0, 0x01};
/// CPU time of one pass over all loops besides I2C, µs.
const uint64_t LOOP_CPU_US = 100;
const uint64_t US_PER_MS = 1000;

struct SimBoard {
  BoardRig rig;
  FakeEspNowLink link;
  FakeAccessPoint no_ap;
  FakeStationRadio radio;
  armcap::SensorBoard core;
  SimBoard(int i, FakeAir* air, const uint8_t* mac)
      : rig(static_cast<uint8_t>(i), YAW_RATE_DPS[i], armcap::board::FIRMWARE_CONFIG),
        link(air, mac, RSSI_DBM[i]),
        radio(&no_ap) {
    radio.espnow = &link;
  }
};

void write_air(const std::string& path, const FakeAir& air) {
  std::vector<uint8_t> out;
  for (size_t i = 0; i < air.log.size(); ++i) {
    const AirPacket& p = air.log[i];
    put_le(out, p.sent_us, 8);
    put_le(out, p.to_dongle ? 1 : 0, 1);
    put_le(out, p.delivered ? 1 : 0, 1);
    out.insert(out.end(), p.mac, p.mac + armcap::MAC_LEN);
    put_le(out, static_cast<uint8_t>(p.rssi_dbm), 1);
    put_le(out, p.bytes.size(), 2);
    out.insert(out.end(), p.bytes.begin(), p.bytes.end());
  }
  save_file(path, out);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s OUT_DIR COMMANDS_FILE\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  const std::vector<TimedBytes> script = read_script(argv[2]);
  FakeAir air;
  FakeDongleRadio dongle_radio(&air);
  FakeHostPort host_port;
  HostClock clock;
  armcap::Dongle dongle;
  dongle.begin(armcap::dongle::DONGLE_CONFIG, &dongle_radio, &clock, &host_port);

  armcap::BoardConfig bc = armcap::board::BOARD_CONFIG;
  bc.transport = armcap::link_kind::ESPNOW;
  bc.dongle_mac = DONGLE_MAC;
  std::vector<SimBoard*> boards;
  for (int i = 0; i < N_BOARDS; ++i) {
    uint8_t mac[armcap::MAC_LEN];
    memcpy(mac, MAC_PREFIX, sizeof MAC_PREFIX);
    mac[armcap::MAC_LEN - 1] = static_cast<uint8_t>(i + 1);
    boards.push_back(new SimBoard(i, &air, mac));
    air.add_board(&boards.back()->link);
  }
  boards[AWAY_BOARD]->link.out_of_range(AWAY_FROM_MS * US_PER_MS, AWAY_TO_MS * US_PER_MS);
  for (int i = 0; i < N_BOARDS; ++i) {
    SimBoard& b = *boards[i];
    b.core.begin(b.rig.fw, bc, &clock, &b.radio, 0, &b.link, 0, b.rig.wires);
  }

  size_t next = 0;
  while (millis() < SIM_MS) {
    while (next < script.size() && script[next].t_ms <= millis()) {
      const std::vector<uint8_t>& bytes = script[next++].bytes;
      host_port.rx.insert(host_port.rx.end(), bytes.begin(), bytes.end());
    }
    dongle.loop();
    for (int i = 0; i < N_BOARDS; ++i) boards[i]->core.loop();
    host::advance_us(LOOP_CPU_US);
  }
  for (int i = 0; i < N_BOARDS * 2; ++i) {  // let the last packets land and be forwarded
    host::advance_us(FakeAir::air_time_us(armcap::ESPNOW_MAX_PAYLOAD));
    dongle.loop();
  }

  if (!save_file(dir + "/serial.bin", host_port.received)) return 2;
  write_air(dir + "/air.bin", air);
  FILE* t = fopen((dir + "/truth.txt").c_str(), "w");
  if (!t) return 2;
  fprintf(t, "sim_ms %u\nboards %d\naway_board %d\naway_ms %u %u\n", SIM_MS, N_BOARDS,
          AWAY_BOARD, AWAY_FROM_MS, AWAY_TO_MS);
  for (int i = 0; i < N_BOARDS; ++i) {
    const SimBoard& b = *boards[i];
    fprintf(t, "board%d_mac", i);
    for (size_t k = 0; k < armcap::MAC_LEN; ++k) fprintf(t, " %u", b.link.mac[k]);
    fprintf(t, "\nboard%d_rssi_dbm %d\nboard%d_packets %u\nboard%d_reconnects %u\n", i,
            b.link.rssi_dbm, i, b.rig.mpu.packets_made, i, b.core.reconnects());
    fprintf(t, "board%d_power_save_disable_calls %u\n", i, b.radio.disable_calls);
  }
  fprintf(t, "espnow_lost_after %u\nespnow_max_payload %u\n", bc.espnow_lost_after,
          static_cast<unsigned>(armcap::ESPNOW_MAX_PAYLOAD));
  fprintf(t, "dongle_forwarded %u\ndongle_bad_frames %u\ndongle_dropped %u\n",
          dongle.counters().forwarded, dongle.counters().bad_frames, dongle.dropped_frames());
  fprintf(t, "dongle_commands_routed %u\ndongle_commands_refused %u\n",
          dongle.counters().commands_routed, dongle.counters().commands_refused);
  fprintf(t, "dongle_power_save_off %d\n", dongle_radio.power_save_off() ? 1 : 0);
  fclose(t);
  for (int i = 0; i < N_BOARDS; ++i) delete boards[i];
  return 0;
}
