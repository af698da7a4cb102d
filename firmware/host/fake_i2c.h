// Simulated I2C devices for host runs of the firmware: MPU6050 with a DMP that fills its FIFO
// with MotionApps 2.0 packets, HMC5883L, QMC5883L, TCA9548A, and the buses they sit on.
//
// Owns register behaviour as far as the firmware and the i2cdevlib stand-in use it, plus
// fault injection (NACK windows, forced FIFO overflow, failing DMP load). Must not know the
// firmware's internals: it only sees bytes on the bus.
#ifndef ARMCAP_FAKE_I2C_H
#define ARMCAP_FAKE_I2C_H

#include <stddef.h>
#include <stdint.h>

#include <vector>

/// One I2C target: a register pointer plus reads and writes.
class FakeDevice {
 public:
  explicit FakeDevice(uint8_t address) : address_(address), ptr_(0) {}
  virtual ~FakeDevice() {}
  uint8_t address() const { return address_; }
  /// A write transaction: first byte sets the register pointer, the rest are data.
  virtual bool write(const uint8_t* d, size_t n);
  /// A read transaction from the register pointer.
  virtual bool read(uint8_t* out, size_t n);
  /// True if the device ACKs right now.
  virtual bool acks() { return true; }

 protected:
  virtual void put(uint8_t reg, uint8_t v) = 0;
  virtual uint8_t get(uint8_t reg) = 0;
  /// Registers that do not auto-increment (FIFO-like).
  virtual bool sticky(uint8_t) const { return false; }
  uint8_t address_;
  uint8_t ptr_;
};

/// HMC5883L: id "H43", data X, Z, Y big-endian, 75 Hz ready flag.
class FakeHmc5883l : public FakeDevice {
 public:
  FakeHmc5883l() : FakeDevice(0x1E), configured(false), last_read_us_(0) {}
  int16_t field[3] = {220, -110, -430};  ///< X, Y, Z raw
  bool configured;

 protected:
  void put(uint8_t reg, uint8_t v);
  uint8_t get(uint8_t reg);

 private:
  uint8_t regs_[16] = {};
  uint64_t last_read_us_;
};

/// QMC5883L: chip id 0xFF at 0x0D, data X, Y, Z little-endian.
class FakeQmc5883l : public FakeDevice {
 public:
  FakeQmc5883l() : FakeDevice(0x0D), configured(false), overflow(false), last_read_us_(0) {}
  int16_t field[3] = {-600, 900, -1200};
  bool configured;
  bool overflow;

 protected:
  void put(uint8_t reg, uint8_t v);
  uint8_t get(uint8_t reg);

 private:
  uint8_t regs_[16] = {};
  uint64_t last_read_us_;
};

/// MPU6050 with a MotionApps 2.0 DMP rotating about z at `yaw_rate_dps`.
class FakeMpu6050 : public FakeDevice {
 public:
  static const size_t PACKET = 42;
  static const size_t FIFO_MAX = 1024;
  explicit FakeMpu6050(double yaw_rate_dps);
  bool acks();
  /// Fault: NACK everything in [from, to) µs; afterwards the chip is power-cycled.
  void unplug(uint64_t from_us, uint64_t to_us) { nack_from_ = from_us; nack_to_ = to_us; }
  /// Fault: fill the FIFO past its end now (as if the firmware had stalled).
  void force_overflow();
  /// Fault: DMP memory writes do not verify (dmpInitialize returns 1).
  bool corrupt_dmp_memory;
  /// Aux device reached through the I2C bypass.
  FakeDevice* aux;
  bool bypass() const { return (regs_[0x37] & 0x02) && !(regs_[0x6A] & 0x20); }
  uint32_t packets_made;      ///< DMP packets generated since boot
  uint32_t overflows_made;    ///< times the FIFO overflowed
  uint32_t power_cycles;      ///< unplug windows that ended

 protected:
  void put(uint8_t reg, uint8_t v);
  uint8_t get(uint8_t reg);
  bool sticky(uint8_t reg) const { return reg == 0x74 || reg == 0x6F; }

 private:
  void catch_up();
  void make_packet(uint64_t t_us);
  void power_on();
  double yaw_rate_dps_;
  uint8_t regs_[128];
  uint8_t mem_[8][256];
  std::vector<uint8_t> fifo_;
  uint64_t next_packet_us_;
  uint64_t nack_from_, nack_to_;
  bool was_unplugged_;
};

/// TCA9548A: one control byte selects channels.
class FakeMux : public FakeDevice {
 public:
  static const int CHANNELS = 8;
  FakeMux() : FakeDevice(0x70), mask(0) {
    for (int c = 0; c < CHANNELS; ++c) cut_from_[c] = cut_to_[c] = 0;
  }
  bool write(const uint8_t* d, size_t n);
  bool read(uint8_t* out, size_t n);
  /// Fault: channel `ch` stops passing anything in [from, to) µs (a broken channel or cable:
  /// the mux still ACKs, the board behind it keeps running but cannot be reached).
  void cut(int ch, uint64_t from_us, uint64_t to_us) {
    cut_from_[ch & 7] = from_us;
    cut_to_[ch & 7] = to_us;
  }
  /// True if channel `ch` is selected and passes traffic now.
  bool passes(int ch) const;
  uint8_t mask;

 protected:
  void put(uint8_t, uint8_t) {}
  uint8_t get(uint8_t) { return mask; }

 private:
  uint64_t cut_from_[CHANNELS];
  uint64_t cut_to_[CHANNELS];
};

/// One I2C controller's wiring: devices directly on it or behind a mux channel.
class FakeBus {
 public:
  FakeBus() : mux(0) {}
  void attach(FakeDevice* d, int channel = -1);
  /// The device answering `addr` now (NULL = NACK); more than one = bus conflict (counted).
  FakeDevice* find(uint8_t addr);
  FakeMux* mux;
  uint32_t conflicts = 0;  ///< transfers where two devices would have answered
  /// Times (ms) the firmware tried to reach a board behind a cut mux channel: one entry per
  /// attempt (transfers closer together than ATTEMPT_GAP_MS count as one).
  std::vector<uint32_t> cut_attempts_ms;
  static const uint32_t ATTEMPT_GAP_MS = 100;

 private:
  struct Entry {
    FakeDevice* dev;
    int channel;
  };
  void note_cut_attempt();
  std::vector<Entry> entries_;
};

#endif
