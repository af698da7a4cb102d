// MPU6050 DMP + magnetometer state machine (see imu.h).
//
// Initialisation uses i2cdevlib (it alone knows the DMP firmware image); the hot path reads
// registers through I2cBus so every transfer's success is checked and counted.
#include "imu.h"

#include <Arduino.h>
#include <stdarg.h>
#include <stdio.h>

#include "MPU6050_6Axis_MotionApps20.h"

namespace armcap {

namespace {
const uint8_t REG_INT_STATUS = 0x3A;
const uint8_t REG_ACCEL_XOUT_H = 0x3B;  // accel x,y,z, temp, gyro x,y,z: 14 bytes, big-endian
const uint8_t REG_USER_CTRL = 0x6A;
const uint8_t REG_FIFO_COUNT_H = 0x72;
const uint8_t REG_FIFO_R_W = 0x74;
const uint8_t REG_WHO_AM_I = 0x75;
const uint8_t WHO_AM_I_MASK = 0x7E;
const uint8_t WHO_AM_I_MPU6050 = 0x68;
const uint8_t INT_FIFO_OFLOW = 0x10;
const uint8_t USER_CTRL_FIFO_RESET = 0x04;
const uint16_t FIFO_SIZE = 1024;
/// Largest DMP packet handled (MotionApps 2.0 sends 42 bytes).
const uint16_t MAX_PACKET = 64;
/// Bank and address of the DMP's FIFO rate divisor (D_0_22 in MotionApps 2.0).
const uint8_t DMP_RATE_BANK = 0x02;
const uint8_t DMP_RATE_ADDR = 0x16;
/// A FIFO overflow stays visible in STATUS for this long.
const uint32_t OVERFLOW_HOLD_MS = 2000;
/// Consecutive magnetometer bus errors before the magnetometer is declared missing.
const uint8_t MAG_MAX_FAILURES = 10;
const uint16_t COUNTER_MAX = 0xFFFF;
const float ACCEL_LSB_PER_G = 16384.0f;  // +-2 g, left by dmpInitialize
const float GYRO_LSB_PER_DPS = 16.4f;    // +-2000 deg/s, set by dmpInitialize
const uint8_t IMU_MPU6050 = 1;
const uint8_t LOG_LINE = 120;

int16_t be16(const uint8_t* b) { return static_cast<int16_t>((b[0] << 8) | b[1]); }
void bump(uint16_t& c) {
  if (c < COUNTER_MAX) ++c;
}
bool saturated(const int16_t* v) {
  for (int i = 0; i < 3; ++i) {
    if (v[i] == 32767 || v[i] == -32768) return true;
  }
  return false;
}
}  // namespace

ImuSensor::ImuSensor()
    : bus_(0), mpu_(0), log_(0), state_(state::ABSENT), err_(err::NONE), ever_seen_(false),
      packet_size_(0), rate_hz_(0), period_us_(0), sample_seq_(0), fifo_overflows_(0), i2c_errors_(0),
      pending_flags_(0), mag_failures_(0), retry_at_ms_(0), retry_delay_ms_(0),
      settle_until_ms_(0), last_overflow_ms_(0), overflow_seen_(false) {
  slot_ = SensorSlot();
  settings_ = SensorSettings();
}

void ImuSensor::attach(const SensorSlot& slot, const SensorSettings& settings, I2cBus* bus,
                       LogSink* log) {
  slot_ = slot;
  settings_ = settings;
  retry_delay_ms_ = settings.retry_min_ms;
  bus_ = bus;
  log_ = log;
  if (!mpu_) mpu_ = new MPU6050_6Axis_MotionApps20(slot.mpu_address, bus->wire());
}

void ImuSensor::logf(uint8_t level, const char* fmt, ...) {
  if (!log_) return;
  char line[LOG_LINE];
  int n = snprintf(line, sizeof line, "sensor %u: ", slot_.id);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line + n, sizeof line - n, fmt, ap);
  va_end(ap);
  log_->log(level, line);
}

bool ImuSensor::fail(uint8_t code, uint32_t now_ms, const char* what) {
  if (code == err::I2C_NACK) bump(i2c_errors_);
  const bool first = state_ != state::ERROR && state_ != state::ABSENT;
  state_ = ever_seen_ || code != err::I2C_NACK ? state::ERROR : state::ABSENT;
  if (first || err_ != code) logf(level::ERROR, "%s (err 0x%02x), retry in %lu ms", what, code,
                                  static_cast<unsigned long>(retry_delay_ms_));
  err_ = code;
  bus_->invalidate_mux();
  retry_at_ms_ = now_ms + retry_delay_ms_;
  retry_delay_ms_ =
      retry_delay_ms_ * 2 > settings_.retry_max_ms ? settings_.retry_max_ms : retry_delay_ms_ * 2;
  return false;
}

uint8_t ImuSensor::poll(uint32_t now_ms, SampleData* out) {
  if (state_ == state::ABSENT || state_ == state::ERROR) {
    if (static_cast<int32_t>(now_ms - retry_at_ms_) < 0) return 0;
    start(now_ms);
    return 0;
  }
  if (state_ == state::SETTLING && static_cast<int32_t>(now_ms - settle_until_ms_) >= 0) {
    state_ = state::OK;
    logf(level::INFO, "settled");
  }
  return service(now_ms, out);
}

bool ImuSensor::start(uint32_t now_ms) {
  state_ = state::INIT;
  if (!bus_->select(slot_.mux_channel)) return fail(err::I2C_NACK, now_ms, "mux not answering");
  uint8_t who = 0;
  if (!bus_->read_regs(slot_.mpu_address, REG_WHO_AM_I, &who, 1)) {
    return fail(err::I2C_NACK, now_ms, "MPU6050 not answering");
  }
  ever_seen_ = true;
  if ((who & WHO_AM_I_MASK) != WHO_AM_I_MPU6050) {
    logf(level::WARN, "WHO_AM_I 0x%02x, expected 0x68", who);
    return fail(err::WHO_AM_I, now_ms, "not an MPU6050");
  }
  mpu_->initialize();
  const uint8_t code = mpu_->dmpInitialize();
  if (code != 0) return fail(code, now_ms, "DMP init failed");
  if (!configure_dmp()) return fail(err::I2C_NACK, now_ms, "DMP configuration failed");
  const MagKind mag = mag_.detect(*bus_);
  err_ = mag == MAG_NONE ? err::MAG_MISSING : err::NONE;
  logf(mag == MAG_NONE ? level::WARN : level::INFO, "DMP ready at %u Hz, magnetometer %s",
       rate_hz_, mag == MAG_HMC5883L ? "HMC5883L" : mag == MAG_QMC5883L ? "QMC5883L" : "missing");
  lpf_accel_.configure(settings_.lpf_cutoff_hz, rate_hz_);
  lpf_gyro_.configure(settings_.lpf_cutoff_hz, rate_hz_);
  mpu_->resetFIFO();
  state_ = state::SETTLING;
  settle_until_ms_ = now_ms + settings_.settling_ms;
  retry_delay_ms_ = settings_.retry_min_ms;
  mag_failures_ = 0;
  return true;
}

bool ImuSensor::configure_dmp() {
  const SensorSlot& s = slot_;
  if (s.gyro_offset[0] || s.gyro_offset[1] || s.gyro_offset[2]) {
    mpu_->setXGyroOffset(s.gyro_offset[0]);
    mpu_->setYGyroOffset(s.gyro_offset[1]);
    mpu_->setZGyroOffset(s.gyro_offset[2]);
  }
  if (s.accel_offset[0] || s.accel_offset[1] || s.accel_offset[2]) {
    mpu_->setXAccelOffset(s.accel_offset[0]);
    mpu_->setYAccelOffset(s.accel_offset[1]);
    mpu_->setZAccelOffset(s.accel_offset[2]);
  }
  const uint8_t div = dmp_rate_divisor(settings_.dmp_rate_hz);
  const uint8_t rate[2] = {0x00, div};
  if (!mpu_->writeMemoryBlock(rate, 2, DMP_RATE_BANK, DMP_RATE_ADDR)) return false;
  rate_hz_ = dmp_rate_hz(div);
  period_us_ = 1000000UL / rate_hz_;
  packet_size_ = mpu_->dmpGetFIFOPacketSize();
  if (packet_size_ == 0 || packet_size_ > MAX_PACKET) return false;
  mpu_->setDMPEnabled(true);
  // The magnetometer hangs off the MPU6050's auxiliary bus: pass it through to ours.
  mpu_->setI2CMasterModeEnabled(false);
  mpu_->setI2CBypassEnabled(true);
  return true;
}

void ImuSensor::overflow(uint32_t now_ms, const char* why) {
  bump(fifo_overflows_);
  pending_flags_ |= flag::FIFO_OVERFLOW;
  last_overflow_ms_ = now_ms;
  overflow_seen_ = true;
  uint8_t uc = 0;
  if (bus_->read_regs(slot_.mpu_address, REG_USER_CTRL, &uc, 1)) {
    bus_->write_reg(slot_.mpu_address, REG_USER_CTRL, uc | USER_CTRL_FIFO_RESET);
  }
  logf(level::WARN, "FIFO reset (%s)", why);
}

uint8_t ImuSensor::service(uint32_t now_ms, SampleData* out) {
  if (!bus_->select(slot_.mux_channel)) return fail(err::I2C_NACK, now_ms, "mux lost");
  uint8_t st = 0;
  uint8_t c[2];
  if (!bus_->read_regs(slot_.mpu_address, REG_INT_STATUS, &st, 1) ||
      !bus_->read_regs(slot_.mpu_address, REG_FIFO_COUNT_H, c, 2)) {
    return fail(err::I2C_NACK, now_ms, "I2C error");
  }
  const uint16_t count = static_cast<uint16_t>((c[0] << 8) | c[1]);
  if ((st & INT_FIFO_OFLOW) || count >= FIFO_SIZE) {
    // Packets are misaligned from here on: drop them all; the gap shows in sample_seq.
    sample_seq_ = static_cast<uint16_t>(sample_seq_ + count / packet_size_);
    overflow(now_ms, "overflow");
    return 0;
  }
  // Whole packets only, so a packet the DMP is still writing stays aligned for next time.
  uint16_t n = count / packet_size_;
  if (n == 0) return 0;
  return drain(now_ms, n > MAX_BATCH ? MAX_BATCH : static_cast<uint8_t>(n), out);
}

// Read `n` packets, oldest first. A packet read late (the loop was held up, e.g. by another
// sensor's DMP init) gets its t_us back-dated by one DMP period per packet still queued
// behind it; raw channels exist only for "now", so only the newest packet carries them.
uint8_t ImuSensor::drain(uint32_t now_ms, uint8_t n, SampleData* out) {
  uint8_t packet[MAX_PACKET];
  for (uint8_t i = 0; i < n; ++i) {
    if (!bus_->read_fifo(slot_.mpu_address, REG_FIFO_R_W, packet, packet_size_)) {
      return fail(err::I2C_NACK, now_ms, "FIFO read error");
    }
    SampleData& s = out[i];
    dmp_quat_q14(packet, s.quat);
    if (!plausible_quat(s.quat)) {
      overflow(now_ms, "misaligned packet");
      return i;
    }
    s.sensor_id = slot_.id;
    s.sample_seq = sample_seq_++;
    s.fields = field::QUAT;
    s.flags = pending_flags_ | (state_ == state::SETTLING ? flag::SETTLING : 0);
    pending_flags_ = 0;
  }
  const uint32_t t_read = micros();
  for (uint8_t i = 0; i < n; ++i) out[i].t_us = t_read - (n - 1 - i) * period_us_;
  SampleData& last = out[n - 1];
  if (!read_raw(last)) return fail(err::I2C_NACK, now_ms, "raw read error");
  last.fields |= field::ACCEL | field::GYRO;
  if (saturated(last.accel) || saturated(last.gyro)) last.flags |= flag::SATURATED;
  lpf_accel_.apply(last.accel);
  lpf_gyro_.apply(last.gyro);
  add_mag(now_ms, last);
  return n;
}

bool ImuSensor::read_raw(SampleData& out) {
  uint8_t b[14];
  if (!bus_->read_regs(slot_.mpu_address, REG_ACCEL_XOUT_H, b, sizeof b)) return false;
  for (int i = 0; i < 3; ++i) {
    out.accel[i] = be16(b + 2 * i);
    out.gyro[i] = be16(b + 8 + 2 * i);
  }
  return true;
}

void ImuSensor::add_mag(uint32_t now_ms, SampleData& out) {
  if (mag_.kind() == MAG_NONE) return;
  const MagPoll r = mag_.poll(*bus_, now_ms);
  if (r == MAG_BUS_ERROR) {
    bump(i2c_errors_);
    if (++mag_failures_ >= MAG_MAX_FAILURES) {
      logf(level::ERROR, "magnetometer lost");
      mag_ = Magnetometer();
      err_ = err::MAG_MISSING;
      return;
    }
  } else {
    mag_failures_ = 0;
  }
  if (!mag_.has_reading()) return;
  for (int i = 0; i < 3; ++i) out.mag[i] = mag_.xyz()[i];
  out.fields |= field::MAG;
  if (r != MAG_FRESH) out.flags |= flag::MAG_STALE;
}

SensorStatus ImuSensor::status(uint32_t now_ms) const {
  SensorStatus s;
  s.id = slot_.id;
  s.state = state_;
  s.err = err_;
  const bool running = state_ == state::SETTLING || state_ == state::OK;
  if (running && overflow_seen_ && now_ms - last_overflow_ms_ < OVERFLOW_HOLD_MS) {
    s.err = err::FIFO_OVERFLOW;
  }
  s.fifo_overflows = fifo_overflows_;
  s.i2c_errors = i2c_errors_;
  return s;
}

SensorInfo ImuSensor::info() const {
  SensorInfo i;
  i.id = slot_.id;
  i.imu = IMU_MPU6050;
  i.mag = static_cast<uint8_t>(mag_.kind());
  i.rate_hz = rate_hz_ ? rate_hz_ : dmp_rate_hz(dmp_rate_divisor(settings_.dmp_rate_hz));
  i.accel_lsb_per_g = ACCEL_LSB_PER_G;
  i.gyro_lsb_per_dps = GYRO_LSB_PER_DPS;
  i.mag_lsb_per_gauss = mag_.lsb_per_gauss();
  i.lpf_cutoff_hz = settings_.lpf_cutoff_hz;
  i.bus = slot_.bus;
  i.mux_channel = slot_.mux_channel < 0 ? NO_SLOT : static_cast<uint8_t>(slot_.mux_channel);
  return i;
}

}  // namespace armcap
