// Simulated run of the whole sketch (setup() + loop()) against fake GY-87 boards.
//
// Owns the scenarios: wiring as in config.h (ARMCAP_SENSORS 3 or 5), a host that opens the
// native port late and sends commands (from a file), and faults. Three sensors: the host stops
// reading for a while, a board is unplugged, a DMP image fails to verify, a FIFO overflows.
// Five sensors: one board is missing, one mux channel stops passing traffic for a while.
// Writes what each port sent and the simulator's ground truth for tests/firmware/firmware_sim.rs.
// Usage: sim OUT_DIR COMMANDS_FILE
//   COMMANDS_FILE lines: "<t_ms> <hex bytes>" (bytes the host writes to the native port)
#include <stdio.h>
#include <stdlib.h>

#include <string>
#include <vector>

#include "Arduino.h"
#include "Wire.h"
#include "config.h"
#include "fake_i2c.h"

void setup();
void loop();

namespace {
/// Scenario timeline, ms (echoed into truth.txt so the test does not repeat them).
const uint32_t SIM_MS = 17000;
const uint32_t USB_OPEN_MS = 300;
/// Until then the forearm's DMP image does not verify (dmpInitialize returns 1).
const uint32_t DMP_BAD_UNTIL_MS = 1200;
const uint32_t UNPLUG_FROM_MS = 3000;
const uint32_t UNPLUG_TO_MS = 3400;
const uint32_t OVERFLOW_AT_MS = 5000;
const uint32_t STALL_FROM_MS = 6000;
const uint32_t STALL_TO_MS = 6600;
/// Five sensors: the board that is not plugged in, and the channel that is cut for a while.
const uint8_t MISSING_ID = armcap::SENSOR_UPPER_ARM_LEFT;
const int CUT_CHANNEL = 4;
const uint32_t CUT_FROM_MS = 4000;
const uint32_t CUT_TO_MS = 9000;
/// CPU time one loop() pass costs besides I2C, µs (the Due runs at 84 MHz).
const uint64_t LOOP_CPU_US = 150;
/// After the run: time steps that let the ports drain, and how many.
const uint64_t DRAIN_STEP_US = 100;
const int DRAIN_STEPS = 20000;
/// Yaw rate of the fake board of sensor id i, deg/s.
double yaw_rate_dps(int id) { return 10.0 * (id + 1); }

struct TimedBytes {
  uint32_t t_ms;
  std::vector<uint8_t> bytes;
};

std::vector<TimedBytes> read_commands(const char* path) {
  std::vector<TimedBytes> out;
  FILE* f = fopen(path, "r");
  if (!f) return out;
  char line[2048];
  while (fgets(line, sizeof line, f)) {
    char* p = line;
    TimedBytes tb;
    tb.t_ms = static_cast<uint32_t>(strtoul(p, &p, 10));
    for (;;) {
      char* q = p;
      unsigned long b = strtoul(p, &q, 16);
      if (q == p) break;
      tb.bytes.push_back(static_cast<uint8_t>(b));
      p = q;
    }
    out.push_back(tb);
  }
  fclose(f);
  return out;
}

bool save(const std::string& path, const std::vector<uint8_t>& bytes) {
  FILE* f = fopen(path.c_str(), "wb");
  if (!f) return false;
  fwrite(bytes.data(), 1, bytes.size(), f);
  fclose(f);
  return true;
}


/// What a scenario wired up, for the run loop and truth.txt.
struct Rig {
  FakeBus bus0, bus1;
  FakeMux mux;
  FakeHmc5883l hmc;
  FakeQmc5883l qmc;
  std::vector<FakeMpu6050*> mpus;  ///< index = sensor id; NULL = not plugged in
  FakeMpu6050* dmp_bad;            ///< board whose DMP image fails to verify early on (or NULL)
  FakeMpu6050* overflows;          ///< board whose FIFO is forced to overflow (or NULL)
  bool stalls;                     ///< the host stops reading for a while
  Rig() : dmp_bad(0), overflows(0), stalls(false) {}
  ~Rig() {
    for (size_t i = 0; i < mpus.size(); ++i) delete mpus[i];
  }
};

// Wiring of the three-sensor table: torso and forearm on mux channels 0 and 1 of Wire, upper
// arm on Wire1; every fault of the one-arm scenario.
void wire_three(Rig& r) {
  for (int id = 0; id < 3; ++id) r.mpus.push_back(new FakeMpu6050(yaw_rate_dps(id)));
  r.mpus[0]->aux = &r.hmc;
  r.mpus[1]->aux = &r.qmc;  // forearm board has no magnetometer: err 0x12
  r.bus0.attach(&r.mux);
  r.bus0.attach(r.mpus[0], 0);
  r.bus0.attach(r.mpus[2], 1);
  r.bus1.attach(r.mpus[1]);
  r.mpus[1]->unplug(UNPLUG_FROM_MS * 1000ull, UNPLUG_TO_MS * 1000ull);
  r.dmp_bad = r.mpus[2];
  r.overflows = r.mpus[2];
  r.stalls = true;
}

// Wiring of the five-sensor table: every board on its own channel of the mux on Wire, one
// board missing, one channel cut for a while.
void wire_five(Rig& r) {
  for (int id = 0; id < 5; ++id) {
    r.mpus.push_back(id == MISSING_ID ? 0 : new FakeMpu6050(yaw_rate_dps(id)));
  }
  r.mpus[0]->aux = &r.hmc;
  r.mpus[1]->aux = &r.qmc;
  r.bus0.attach(&r.mux);
  for (int id = 0; id < 5; ++id) {
    if (r.mpus[id]) r.bus0.attach(r.mpus[id], armcap::SENSOR_TABLE[id].mux_channel);
  }
  r.mux.cut(CUT_CHANNEL, CUT_FROM_MS * 1000ull, CUT_TO_MS * 1000ull);
}

void feed_commands(const std::vector<TimedBytes>& commands, size_t& next, uint32_t now) {
  while (next < commands.size() && commands[next].t_ms <= now) {
    const std::vector<uint8_t>& b = commands[next++].bytes;
    SerialUSB.rx.insert(SerialUSB.rx.end(), b.begin(), b.end());
  }
}

bool write_truth(const std::string& path, const Rig& r, uint64_t loops, uint64_t max_loop_us) {
  FILE* t = fopen(path.c_str(), "w");
  if (!t) return false;
  fprintf(t, "sensors %u\nsim_ms %u\nusb_open_ms %u\n", static_cast<unsigned>(r.mpus.size()),
          SIM_MS, USB_OPEN_MS);
  if (r.mpus.size() == 3) {
    fprintf(t, "unplug_ms %u %u\noverflow_ms %u\nstall_ms %u %u\n", UNPLUG_FROM_MS,
            UNPLUG_TO_MS, OVERFLOW_AT_MS, STALL_FROM_MS, STALL_TO_MS);
    fprintf(t, "dmp_bad_until_ms %u\npower_cycles %u\n", DMP_BAD_UNTIL_MS,
            r.mpus[1]->power_cycles);
  } else {
    fprintf(t, "missing_id %u\ncut_channel %d\ncut_ms %u %u\n", MISSING_ID, CUT_CHANNEL,
            CUT_FROM_MS, CUT_TO_MS);
    fprintf(t, "cut_attempts_ms");
    for (size_t i = 0; i < r.bus0.cut_attempts_ms.size(); ++i) {
      fprintf(t, " %u", r.bus0.cut_attempts_ms[i]);
    }
    fprintf(t, "\n");
  }
  fprintf(t, "packets");
  for (size_t i = 0; i < r.mpus.size(); ++i) fprintf(t, " %u", r.mpus[i] ? r.mpus[i]->packets_made : 0);
  fprintf(t, "\nfake_overflows");
  for (size_t i = 0; i < r.mpus.size(); ++i) fprintf(t, " %u", r.mpus[i] ? r.mpus[i]->overflows_made : 0);
  fprintf(t, "\nwould_block %llu %llu\n", static_cast<unsigned long long>(SerialUSB.would_block),
          static_cast<unsigned long long>(Serial.would_block));
  fprintf(t, "bus_conflicts %u %u\n", r.bus0.conflicts, r.bus1.conflicts);
  fprintf(t, "mags_configured %d %d\n", r.hmc.configured ? 1 : 0, r.qmc.configured ? 1 : 0);
  fprintf(t, "loops %llu\nmax_loop_us %llu\n", static_cast<unsigned long long>(loops),
          static_cast<unsigned long long>(max_loop_us));
  fclose(t);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s OUT_DIR COMMANDS_FILE\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  std::vector<TimedBytes> commands = read_commands(argv[2]);
  Rig rig;
  if (armcap::SENSOR_COUNT == 5) {
    wire_five(rig);
  } else {
    wire_three(rig);
  }
  Wire.bus = &rig.bus0;
  Wire1.bus = &rig.bus1;
  SerialUSB.host_open = false;
  if (rig.dmp_bad) rig.dmp_bad->corrupt_dmp_memory = true;

  setup();
  uint64_t loops = 0, max_loop_us = 0;
  size_t next_cmd = 0;
  bool overflow_done = false;
  while (millis() < SIM_MS) {
    const uint32_t now = millis();
    SerialUSB.host_open = now >= USB_OPEN_MS;
    SerialUSB.host_reading = !(rig.stalls && now >= STALL_FROM_MS && now < STALL_TO_MS);
    if (rig.dmp_bad) rig.dmp_bad->corrupt_dmp_memory = now < DMP_BAD_UNTIL_MS;
    feed_commands(commands, next_cmd, now);
    if (rig.overflows && !overflow_done && now >= OVERFLOW_AT_MS) {
      rig.overflows->force_overflow();
      overflow_done = true;
    }
    const uint64_t t0 = host::now_us();
    loop();
    const uint64_t spent = host::now_us() - t0;
    if (spent > max_loop_us) max_loop_us = spent;
    host::advance_us(LOOP_CPU_US);
    ++loops;
  }
  for (int i = 0; i < DRAIN_STEPS; ++i) host::advance_us(DRAIN_STEP_US);

  if (!save(dir + "/usb.bin", SerialUSB.received) || !save(dir + "/uart.bin", Serial.received)) {
    perror("save");
    return 2;
  }
  return write_truth(dir + "/truth.txt", rig, loops, max_loop_us) ? 0 : 2;
}
