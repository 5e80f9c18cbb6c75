// limbfuse_mpu6050: streams raw MPU-6050 readings for limbfuse over USB serial.
//
// One or two MPU-6050 boards on the I2C bus (AD0 low = 0x68 = id 0, AD0 high = 0x69 = id 1),
// sampled at RATE_HZ. The host converts counts to SI units itself, from the header line:
//
//   # limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200 sensors=2
//   t_us,id,ax,ay,az,gx,gy,gz,temp
//
// t_us is micros() at the read, id the sensor's index, then raw signed 16-bit counts, and the
// raw temperature (degrees C = raw / 340 + 36.53). The header is repeated every 1000 lines so a
// host that connects late still learns the ranges. No library needed beyond Wire.
//
// Wiring (Arduino Uno / Nano): MPU-6050 VCC -> 5V (the GY-521 board has a regulator), GND -> GND,
// SCL -> A5, SDA -> A4; second sensor the same with its AD0 pin tied to VCC.
// Flash with the Arduino IDE (board: your Arduino, then Upload) or arduino-cli:
//   arduino-cli compile --fqbn arduino:avr:uno assets/firmware/limbfuse_mpu6050
//   arduino-cli upload -p /dev/ttyACM0 --fqbn arduino:avr:uno assets/firmware/limbfuse_mpu6050

#include <Wire.h>

#define BAUD 500000          // exact on 16 MHz boards; 2 sensors x 200 Hz need more than 115200
#define RATE_HZ 200
#define SENSORS 2            // 1 or 2
#define ACCEL_RANGE_G 2      // 2, 4, 8 or 16
#define GYRO_RANGE_DPS 250   // 250, 500, 1000 or 2000

const uint8_t ADDRESSES[2] = {0x68, 0x69};
uint8_t present[2] = {0, 0};
unsigned long next_us = 0;
unsigned long lines = 0;

uint8_t rangeBits(int value, int smallest) {
  uint8_t bits = 0;
  while (value > smallest && bits < 3) { value /= 2; bits++; }
  return bits << 3;
}

bool writeRegister(uint8_t address, uint8_t reg, uint8_t value) {
  Wire.beginTransmission(address);
  Wire.write(reg);
  Wire.write(value);
  return Wire.endTransmission() == 0;
}

void header() {
  Serial.print(F("# limbfuse-mpu6050 v1 accel_range_g="));
  Serial.print(ACCEL_RANGE_G);
  Serial.print(F(" gyro_range_dps="));
  Serial.print(GYRO_RANGE_DPS);
  Serial.print(F(" rate_hz="));
  Serial.print(RATE_HZ);
  Serial.print(F(" sensors="));
  Serial.println(SENSORS);
}

void setup() {
  Serial.begin(BAUD);
  Wire.begin();
  Wire.setClock(400000);
  for (uint8_t i = 0; i < SENSORS; i++) {
    uint8_t a = ADDRESSES[i];
    present[i] = writeRegister(a, 0x6B, 0x01)          // wake, clock from the gyro's PLL
              && writeRegister(a, 0x1A, 0x02)          // DLPF ~94 Hz
              && writeRegister(a, 0x19, 1000 / RATE_HZ - 1)  // sample rate divider (1 kHz base)
              && writeRegister(a, 0x1B, rangeBits(GYRO_RANGE_DPS, 250))
              && writeRegister(a, 0x1C, rangeBits(ACCEL_RANGE_G, 2));
    if (!present[i]) {
      Serial.print(F("# no MPU-6050 answers at 0x"));
      Serial.println(a, HEX);
    }
  }
  header();
  next_us = micros();
}

void loop() {
  if ((long)(micros() - next_us) < 0) return;
  next_us += 1000000UL / RATE_HZ;
  for (uint8_t i = 0; i < SENSORS; i++) {
    if (!present[i]) continue;
    Wire.beginTransmission(ADDRESSES[i]);
    Wire.write(0x3B);                                  // ACCEL_XOUT_H: 14 bytes follow
    if (Wire.endTransmission(false) != 0) continue;
    unsigned long t = micros();
    if (Wire.requestFrom(ADDRESSES[i], (uint8_t)14) != 14) continue;
    int16_t v[7];
    for (uint8_t k = 0; k < 7; k++) {
      uint8_t high = Wire.read();  // two statements: the order of reads in one expression is unspecified
      uint8_t low = Wire.read();
      v[k] = (int16_t)((high << 8) | low);
    }
    // v: ax ay az temp gx gy gz; the line puts temperature last.
    Serial.print(t); Serial.print(',');
    Serial.print(i); Serial.print(',');
    Serial.print(v[0]); Serial.print(',');
    Serial.print(v[1]); Serial.print(',');
    Serial.print(v[2]); Serial.print(',');
    Serial.print(v[4]); Serial.print(',');
    Serial.print(v[5]); Serial.print(',');
    Serial.print(v[6]); Serial.print(',');
    Serial.println(v[3]);
    if (++lines % 1000 == 0) header();
  }
}
