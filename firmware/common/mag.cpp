// HMC5883L / QMC5883L drivers (see mag.h). Register facts from the two datasheets.
#include "mag.h"

namespace armcap {

namespace {
const uint8_t HMC_ADDR = 0x1E;
const uint8_t HMC_CRA = 0x00;
const uint8_t HMC_CRB = 0x01;
const uint8_t HMC_MODE = 0x02;
const uint8_t HMC_DATA = 0x03;  // X MSB, X LSB, Z MSB, Z LSB, Y MSB, Y LSB
const uint8_t HMC_STATUS = 0x09;
const uint8_t HMC_ID = 0x0A;  // 'H', '4', '3'
const uint8_t HMC_CRA_8AVG_75HZ = 0x78;
const uint8_t HMC_CRB_1_3GA = 0x20;  // 1090 LSB/gauss
const uint8_t HMC_CONTINUOUS = 0x00;
const uint8_t HMC_READY = 0x01;
const uint32_t HMC_PERIOD_MS = 13;  // 75 Hz
const float HMC_LSB_PER_GAUSS = 1090.0f;

const uint8_t QMC_ADDR = 0x0D;
const uint8_t QMC_DATA = 0x00;  // X LSB, X MSB, Y LSB, Y MSB, Z LSB, Z MSB
const uint8_t QMC_STATUS = 0x06;
const uint8_t QMC_CTRL1 = 0x09;
const uint8_t QMC_SET_RESET = 0x0B;
const uint8_t QMC_CHIP_ID = 0x0D;
const uint8_t QMC_CHIP_ID_VALUE = 0xFF;
const uint8_t QMC_CONT_100HZ_8G_OSR512 = 0x19;
const uint8_t QMC_SET_RESET_PERIOD = 0x01;
const uint8_t QMC_DRDY = 0x01;
const uint8_t QMC_OVL = 0x02;
const uint32_t QMC_PERIOD_MS = 10;  // 100 Hz
const float QMC_LSB_PER_GAUSS = 3000.0f;  // 8 G range

int16_t be16(const uint8_t* b) { return static_cast<int16_t>((b[0] << 8) | b[1]); }
int16_t le16(const uint8_t* b) { return static_cast<int16_t>((b[1] << 8) | b[0]); }
}  // namespace

MagKind Magnetometer::detect(I2cBus& bus) {
  kind_ = MAG_NONE;
  has_reading_ = false;
  uint8_t id[3];
  if (bus.read_regs(HMC_ADDR, HMC_ID, id, 3) && id[0] == 'H' && id[1] == '4' && id[2] == '3') {
    if (configure_hmc(bus)) kind_ = MAG_HMC5883L;
  } else if (bus.read_regs(QMC_ADDR, QMC_CHIP_ID, id, 1) && id[0] == QMC_CHIP_ID_VALUE) {
    if (configure_qmc(bus)) kind_ = MAG_QMC5883L;
  }
  return kind_;
}

bool Magnetometer::configure_hmc(I2cBus& bus) {
  return bus.write_reg(HMC_ADDR, HMC_CRA, HMC_CRA_8AVG_75HZ) &&
         bus.write_reg(HMC_ADDR, HMC_CRB, HMC_CRB_1_3GA) &&
         bus.write_reg(HMC_ADDR, HMC_MODE, HMC_CONTINUOUS);
}

bool Magnetometer::configure_qmc(I2cBus& bus) {
  return bus.write_reg(QMC_ADDR, QMC_SET_RESET, QMC_SET_RESET_PERIOD) &&
         bus.write_reg(QMC_ADDR, QMC_CTRL1, QMC_CONT_100HZ_8G_OSR512);
}

float Magnetometer::lsb_per_gauss() const {
  if (kind_ == MAG_HMC5883L) return HMC_LSB_PER_GAUSS;
  if (kind_ == MAG_QMC5883L) return QMC_LSB_PER_GAUSS;
  return 0.0f;
}

MagPoll Magnetometer::poll(I2cBus& bus, uint32_t now_ms) {
  const uint32_t period = kind_ == MAG_HMC5883L ? HMC_PERIOD_MS : QMC_PERIOD_MS;
  if (kind_ == MAG_NONE || (has_reading_ && now_ms - last_ms_ < period)) return MAG_NOT_DUE;
  MagPoll r = kind_ == MAG_HMC5883L ? read_hmc(bus) : read_qmc(bus);
  if (r == MAG_FRESH) {
    last_ms_ = now_ms;
    has_reading_ = true;
  }
  return r;
}

MagPoll Magnetometer::read_hmc(I2cBus& bus) {
  uint8_t st = 0;
  if (!bus.read_regs(HMC_ADDR, HMC_STATUS, &st, 1)) return MAG_BUS_ERROR;
  if (!(st & HMC_READY)) return MAG_NOT_READY;
  uint8_t b[6];
  if (!bus.read_regs(HMC_ADDR, HMC_DATA, b, 6)) return MAG_BUS_ERROR;
  xyz_[0] = be16(b);
  xyz_[1] = be16(b + 4);  // registers are X, Z, Y
  xyz_[2] = be16(b + 2);
  return MAG_FRESH;
}

MagPoll Magnetometer::read_qmc(I2cBus& bus) {
  uint8_t st = 0;
  if (!bus.read_regs(QMC_ADDR, QMC_STATUS, &st, 1)) return MAG_BUS_ERROR;
  if (!(st & QMC_DRDY)) return MAG_NOT_READY;
  uint8_t b[6];
  if (!bus.read_regs(QMC_ADDR, QMC_DATA, b, 6)) return MAG_BUS_ERROR;
  for (int i = 0; i < 3; ++i) xyz_[i] = (st & QMC_OVL) ? MAG_OVERFLOW : le16(b + 2 * i);
  return MAG_FRESH;
}

}  // namespace armcap
