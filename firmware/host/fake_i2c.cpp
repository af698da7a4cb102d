// Simulated I2C devices (see fake_i2c.h). Register numbers from the MPU-6000/6050 register
// map, the HMC5883L and QMC5883L datasheets, and the MotionApps 2.0 packet layout.
#include "fake_i2c.h"

#include <math.h>
#include <string.h>

#include "Arduino.h"

namespace {
const double PI = 3.14159265358979323846;
const double Q30 = 1073741824.0;
const uint64_t DMP_BASE_PERIOD_US = 5000;  // 200 Hz
const uint64_t HMC_PERIOD_US = 13333;      // 75 Hz
const uint64_t QMC_PERIOD_US = 10000;      // 100 Hz
const double GYRO_LSB_PER_DPS = 16.4;

void put_be32(uint8_t* p, int32_t v) {
  const uint32_t u = static_cast<uint32_t>(v);
  p[0] = static_cast<uint8_t>(u >> 24);
  p[1] = static_cast<uint8_t>(u >> 16);
  p[2] = static_cast<uint8_t>(u >> 8);
  p[3] = static_cast<uint8_t>(u);
}
uint8_t hi(int16_t v) { return static_cast<uint8_t>(static_cast<uint16_t>(v) >> 8); }
uint8_t lo(int16_t v) { return static_cast<uint8_t>(static_cast<uint16_t>(v) & 0xFF); }
}  // namespace

bool FakeDevice::write(const uint8_t* d, size_t n) {
  if (n == 0) return true;
  ptr_ = d[0];
  for (size_t i = 1; i < n; ++i) {
    put(ptr_, d[i]);
    if (!sticky(ptr_)) ++ptr_;
  }
  return true;
}

bool FakeDevice::read(uint8_t* out, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    out[i] = get(ptr_);
    if (!sticky(ptr_)) ++ptr_;
  }
  return true;
}

void FakeHmc5883l::put(uint8_t reg, uint8_t v) {
  if (reg < sizeof regs_) regs_[reg] = v;
  if (reg == 0x02 && v == 0x00) configured = true;
}

uint8_t FakeHmc5883l::get(uint8_t reg) {
  const uint64_t now = host::now_us();
  switch (reg) {
    case 0x0A: return 'H';
    case 0x0B: return '4';
    case 0x0C: return '3';
    case 0x09: return configured && now - last_read_us_ >= HMC_PERIOD_US ? 0x01 : 0x00;
    case 0x03: return hi(field[0]);
    case 0x04: return lo(field[0]);
    case 0x05: return hi(field[2]);
    case 0x06: return lo(field[2]);
    case 0x07: return hi(field[1]);
    case 0x08:
      last_read_us_ = now;
      return lo(field[1]);
    default: return reg < sizeof regs_ ? regs_[reg] : 0;
  }
}

void FakeQmc5883l::put(uint8_t reg, uint8_t v) {
  if (reg < sizeof regs_) regs_[reg] = v;
  if (reg == 0x09 && (v & 0x03) == 0x01) configured = true;
}

uint8_t FakeQmc5883l::get(uint8_t reg) {
  const uint64_t now = host::now_us();
  if (reg == 0x0D) return 0xFF;
  if (reg == 0x06) {
    const bool ready = configured && now - last_read_us_ >= QMC_PERIOD_US;
    return static_cast<uint8_t>((ready ? 0x01 : 0) | (overflow ? 0x02 : 0));
  }
  if (reg <= 0x05) {
    const int16_t v = field[reg / 2];
    if (reg == 0x05) last_read_us_ = now;
    return reg % 2 == 0 ? lo(v) : hi(v);
  }
  return reg < sizeof regs_ ? regs_[reg] : 0;
}

FakeMpu6050::FakeMpu6050(double yaw_rate_dps)
    : FakeDevice(0x68), corrupt_dmp_memory(false), aux(0), packets_made(0), overflows_made(0),
      power_cycles(0), yaw_rate_dps_(yaw_rate_dps), next_packet_us_(0), nack_from_(0),
      nack_to_(0), was_unplugged_(false) {
  power_on();
}

void FakeMpu6050::power_on() {
  memset(regs_, 0, sizeof regs_);
  memset(mem_, 0, sizeof mem_);
  regs_[0x75] = 0x68;
  regs_[0x6B] = 0x40;  // asleep after reset
  fifo_.clear();
}

bool FakeMpu6050::acks() {
  const uint64_t now = host::now_us();
  if (now >= nack_from_ && now < nack_to_) {
    was_unplugged_ = true;
    return false;
  }
  if (was_unplugged_) {  // plugged back in: a fresh chip
    was_unplugged_ = false;
    ++power_cycles;
    power_on();
  }
  return true;
}

void FakeMpu6050::force_overflow() {
  catch_up();
  while (fifo_.size() < FIFO_MAX) make_packet(host::now_us());
  make_packet(host::now_us());
}

void FakeMpu6050::make_packet(uint64_t t_us) {
  uint8_t p[PACKET] = {};
  const double half = yaw_rate_dps_ * PI / 180.0 * (static_cast<double>(t_us) * 1e-6) / 2.0;
  put_be32(p + 0, static_cast<int32_t>(lround(cos(half) * (Q30 - 1))));
  put_be32(p + 12, static_cast<int32_t>(lround(sin(half) * (Q30 - 1))));
  put_be32(p + 24, static_cast<int32_t>(lround(yaw_rate_dps_ * GYRO_LSB_PER_DPS)) << 16);
  put_be32(p + 36, 16384 << 16);
  fifo_.insert(fifo_.end(), p, p + PACKET);
  ++packets_made;
  if (fifo_.size() > FIFO_MAX) {  // the chip keeps the newest bytes: packets misalign
    fifo_.erase(fifo_.begin(), fifo_.begin() + (fifo_.size() - FIFO_MAX));
    regs_[0x3A] |= 0x10;
    ++overflows_made;
  }
}

void FakeMpu6050::catch_up() {
  const uint64_t now = host::now_us();
  const bool running = (regs_[0x6A] & 0x80) != 0;
  const uint64_t period = DMP_BASE_PERIOD_US * (1 + mem_[2][0x17]);
  if (!running) {
    next_packet_us_ = now + period;
    return;
  }
  while (next_packet_us_ <= now) {
    make_packet(next_packet_us_);
    next_packet_us_ += period;
  }
}

void FakeMpu6050::put(uint8_t reg, uint8_t v) {
  catch_up();
  if (reg == 0x6B && (v & 0x80)) {
    power_on();
    return;
  }
  if (reg == 0x6A) {
    if (v & 0x04) fifo_.clear();
    regs_[reg] = v & ~0x0F;  // reset bits clear themselves
    return;
  }
  if (reg == 0x6F) {
    uint8_t& addr = regs_[0x6E];
    mem_[regs_[0x6D] & 7][addr++] = corrupt_dmp_memory ? static_cast<uint8_t>(v ^ 0x5A) : v;
    return;
  }
  if (reg < sizeof regs_) regs_[reg] = v;
}

uint8_t FakeMpu6050::get(uint8_t reg) {
  catch_up();
  switch (reg) {
    case 0x3A: {
      const uint8_t v = regs_[0x3A];
      regs_[0x3A] = 0;
      return v;
    }
    case 0x72: return static_cast<uint8_t>(fifo_.size() >> 8);
    case 0x73: return static_cast<uint8_t>(fifo_.size() & 0xFF);
    case 0x74: {
      if (fifo_.empty()) return 0;
      const uint8_t v = fifo_.front();
      fifo_.erase(fifo_.begin());
      return v;
    }
    case 0x6F: {
      uint8_t& addr = regs_[0x6E];
      return mem_[regs_[0x6D] & 7][addr++];
    }
    default: break;
  }
  if (reg >= 0x3B && reg <= 0x48) {
    const int16_t raw[7] = {120, -80, 16300, 0, 3, -2,
                            static_cast<int16_t>(lround(yaw_rate_dps_ * GYRO_LSB_PER_DPS))};
    const int16_t v = raw[(reg - 0x3B) / 2];
    return (reg - 0x3B) % 2 == 0 ? hi(v) : lo(v);
  }
  return reg < sizeof regs_ ? regs_[reg] : 0;
}

bool FakeMux::write(const uint8_t* d, size_t n) {
  if (n > 0) mask = d[n - 1];
  return true;
}

bool FakeMux::passes(int ch) const {
  const uint64_t now = host::now_us();
  const bool cut = now >= cut_from_[ch & 7] && now < cut_to_[ch & 7];
  return ((mask >> (ch & 7)) & 1) && !cut;
}

bool FakeMux::read(uint8_t* out, size_t n) {
  for (size_t i = 0; i < n; ++i) out[i] = mask;
  return true;
}

void FakeBus::note_cut_attempt() {
  const uint32_t now_ms = static_cast<uint32_t>(host::now_us() / 1000);
  if (cut_attempts_ms.empty() || now_ms - cut_attempts_ms.back() >= ATTEMPT_GAP_MS) {
    cut_attempts_ms.push_back(now_ms);
  }
}

void FakeBus::attach(FakeDevice* d, int channel) {
  Entry e = {d, channel};
  entries_.push_back(e);
  FakeMux* m = dynamic_cast<FakeMux*>(d);
  if (m) mux = m;
}

FakeDevice* FakeBus::find(uint8_t addr) {
  FakeDevice* found = 0;
  int answering = 0;
  for (size_t i = 0; i < entries_.size(); ++i) {
    const Entry& e = entries_[i];
    const bool visible = e.channel < 0 || (mux && mux->passes(e.channel));
    const bool selected = e.channel >= 0 && mux && ((mux->mask >> e.channel) & 1);
    if (!visible && selected && e.dev->address() == addr) note_cut_attempt();
    if (!visible || !e.dev->acks()) continue;
    FakeDevice* hit = e.dev->address() == addr ? e.dev : 0;
    FakeMpu6050* mpu = dynamic_cast<FakeMpu6050*>(e.dev);
    if (!hit && mpu && mpu->bypass() && mpu->aux && mpu->aux->address() == addr) hit = mpu->aux;
    if (hit) {
      if (!found) found = hit;
      ++answering;
    }
  }
  if (answering > 1) ++conflicts;
  return found;
}
