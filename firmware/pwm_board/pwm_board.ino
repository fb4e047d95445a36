// softarm PWM / regulator board firmware: Arduino Mega 2560 + PCA9685 (16 heater channels)
// + 8 digital pressure regulators (12-bit timer PWM set-points, 10-bit ADC read-back).
//
// Speaks the board protocol of python/softarm/hardware/wire/board_frames.py, and behaves like the
// simulated twin python/softarm/hardware/sim/board_sim.py (keep the two in step):
//
//   wire frame : 0x00 COBS( version:u8 | type:u8 | seq:u16 | payload | crc:u16 ) 0x00, LE,
//                crc = CRC-16/XMODEM (avr-libc _crc_xmodem_update) over version..payload.
//   host->board: HELLO, SET_OUTPUTS, GET_STATUS, ALL_OFF, SET_WATCHDOG
//   board->host: READY (after reset and on HELLO), STATUS (answers every command), WATCHDOG
//
// Safety:
//   * software watchdog: when no new set-point (an applied SET_OUTPUTS) arrived for watchdog_ms
//     (default 150 ms, again after every reset) every heater is switched fully off (PCA9685
//     setPWM(ch, 0, 4096)) and every regulator vented. GET_STATUS, HELLO, stale, refused or
//     unknown commands do not feed it: a host that only polls must not keep the heaters on;
//   * AVR hardware watchdog (250 ms): a hung sketch resets, and setup() starts with all off.
//     setup() clears WDRF in MCUSR before wdt_disable(): while WDRF is set the hardware keeps
//     WDE on, so after a watchdog reset the board would reset again and again in setup();
//   * PCA9685 /OE is driven by OE_PIN with an external pull-up, so while the Mega is in reset
//     (pins high impedance) the outputs are disabled;
//   * a SET_OUTPUTS with an impossible value is refused and switches everything off.
//
// Timing: at 1 Mbaud a 55-byte SET_OUTPUTS frame takes 0.55 ms on the wire. Only changed heater
// channels are written over I2C (400 kHz, about 126 us per channel measured), so an update of all
// 16 channels keeps the main loop busy about 2.2 ms with the frame overhead: more than the 2 ms
// period of a 500 Hz host. The host computes this budget (board_frames.board_busy_us) from the
// scenario's profiles in its pre-flight and refuses a rate the board cannot keep.

#include <Arduino.h>
#include <Wire.h>
#include <avr/wdt.h>
#include <util/crc16.h>

// ---- protocol constants (wire/board_frames.py) ---------------------------------------------
static const uint8_t PROTOCOL_VERSION = 1;
static const uint16_t FIRMWARE_VERSION = 0x0100;
static const uint8_t N_PWM = 16;
static const uint8_t N_PRESSURE = 8;
static const uint8_t MAX_PRESSURE_CHANNELS = 16;
static const uint16_t PWM_MAX_COUNT = 4095;
static const uint16_t SETPOINT_MAX_COUNT = 4095;
static const uint16_t WATCHDOG_MIN_MS = 50;
static const uint16_t WATCHDOG_MAX_MS = 2000;
static const uint16_t WATCHDOG_DEFAULT_MS = 150;

enum : uint8_t {
  HELLO = 0x01, SET_OUTPUTS = 0x02, GET_STATUS = 0x03, ALL_OFF = 0x04, SET_WATCHDOG = 0x05,
  READY = 0x80, STATUS = 0x81, WATCHDOG = 0x82
};
enum : uint8_t {
  RESULT_OK = 0, RESULT_OUT_OF_RANGE = 1, RESULT_STALE_SEQ = 2, RESULT_BAD_LENGTH = 3,
  RESULT_UNKNOWN_TYPE = 4, RESULT_BAD_VERSION = 5
};
static const uint8_t FLAG_OUTPUTS_OFF = 0x01;
static const uint8_t FLAG_WATCHDOG_TRIPPED = 0x02;

// header(4) + SET_OUTPUTS with 16 pressure channels (2*16 + 1 + 2*16) + crc(2) + slack(8)
static const uint8_t MAX_FRAME = 4 + 2 * N_PWM + 1 + 2 * MAX_PRESSURE_CHANNELS + 2 + 8;
static const uint8_t MAX_ENCODED = MAX_FRAME + MAX_FRAME / 254 + 2;

// ---- pins ---------------------------------------------------------------------------------------
static const uint8_t OE_PIN = 22;  // PCA9685 /OE, active low, external pull-up to 5 V
// Regulator set-point outputs on 16-bit timers run as 12-bit PWM (ICRn = 4095, 3.9 kHz), RC
// filtered and amplified to the regulators' 0-10 V input.
static volatile uint16_t *const SETPOINT_OCR[N_PRESSURE] = {
  &OCR1A, &OCR1B, &OCR1C,   // pins 11, 12, 13
  &OCR3A, &OCR3B, &OCR3C,   // pins 5, 2, 3
  &OCR4A, &OCR4B            // pins 6, 7
};
static const uint8_t SETPOINT_PIN[N_PRESSURE] = {11, 12, 13, 5, 2, 3, 6, 7};
static const uint8_t MONITOR_PIN[N_PRESSURE] = {A0, A1, A2, A3, A4, A5, A6, A7};

// ---- PCA9685 ------------------------------------------------------------------------------------
static const uint8_t PCA_ADDR = 0x40;
static const uint8_t PCA_MODE1 = 0x00, PCA_MODE2 = 0x01, PCA_LED0_ON_L = 0x06;
static const uint8_t PCA_ALL_LED_OFF_H = 0xFD, PCA_PRESCALE = 0xFE;

static void pcaWrite(uint8_t reg, uint8_t value) {
  Wire.beginTransmission(PCA_ADDR);
  Wire.write(reg);
  Wire.write(value);
  Wire.endTransmission();
}

static void pcaBegin(uint16_t pwm_hz) {
  pcaWrite(PCA_MODE1, 0x10);                                    // sleep to set the prescaler
  uint8_t prescale = (uint8_t)(25000000.0 / (4096.0 * pwm_hz) + 0.5) - 1;
  pcaWrite(PCA_PRESCALE, prescale);
  pcaWrite(PCA_MODE1, 0x20);                                    // wake, auto-increment
  delay(1);                                                     // oscillator start-up
  pcaWrite(PCA_MODE1, 0xA0);                                    // restart, auto-increment
  pcaWrite(PCA_MODE2, 0x04);                                    // totem-pole outputs
}

// counts 0 -> fully off, i.e. setPWM(ch, 0, 4096); 4095 -> fully on; else on at 0, off at counts.
static void pcaSetChannel(uint8_t ch, uint16_t counts) {
  uint16_t on = 0, off = counts;
  if (counts == 0) { on = 0; off = 4096; }
  else if (counts >= PWM_MAX_COUNT) { on = 4096; off = 0; }
  Wire.beginTransmission(PCA_ADDR);
  Wire.write(PCA_LED0_ON_L + 4 * ch);
  Wire.write(on & 0xFF);
  Wire.write(on >> 8);
  Wire.write(off & 0xFF);
  Wire.write(off >> 8);
  Wire.endTransmission();
}

static void pcaAllOff() {
  pcaWrite(PCA_ALL_LED_OFF_H, 0x10);  // the full-off bit of every channel at once
}

// ---- state --------------------------------------------------------------------------------------
static uint16_t pwm_counts[N_PWM];
static uint16_t setpoints[N_PRESSURE];
static uint16_t pressure_adc[N_PRESSURE];
static bool outputs_off = true;
static bool watchdog_latched = false;
static bool have_seq = false;
static uint16_t last_seq = 0;
static uint16_t rx_bad = 0;
static uint16_t rx_stale = 0;
static uint16_t watchdog_ms = WATCHDOG_DEFAULT_MS;  // default again after every reset
static uint32_t last_valid_ms = 0;
static uint8_t adc_next = 0;

static uint8_t rxbuf[MAX_ENCODED + 1];
static uint8_t rxlen = 0;
static bool rx_discarding = false;

// ---- framing --------------------------------------------------------------------------------------
static uint16_t crc16(const uint8_t *data, uint8_t n) {
  uint16_t crc = 0;
  for (uint8_t i = 0; i < n; i++) crc = _crc_xmodem_update(crc, data[i]);
  return crc;
}

// COBS decode in -> out; returns the decoded length, or -1 if malformed.
static int cobsDecode(const uint8_t *in, uint8_t n, uint8_t *out, uint8_t cap) {
  uint8_t i = 0, o = 0;
  while (i < n) {
    uint8_t code = in[i];
    if (code == 0 || (uint16_t)i + code > n) return -1;
    i++;
    for (uint8_t k = 1; k < code; k++) {
      if (in[i] == 0 || o >= cap) return -1;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) {
      if (o >= cap) return -1;
      out[o++] = 0;
    }
  }
  return o;
}

static void sendFrame(uint8_t type, uint16_t seq, const uint8_t *payload, uint8_t n) {
  // leading delimiter: ends any line noise before it, so this frame is not lost with the noise
  Serial.write((uint8_t)0);
  uint8_t raw[MAX_FRAME];
  uint8_t len = 0;
  raw[len++] = PROTOCOL_VERSION;
  raw[len++] = type;
  raw[len++] = seq & 0xFF;
  raw[len++] = seq >> 8;
  for (uint8_t i = 0; i < n; i++) raw[len++] = payload[i];
  uint16_t crc = crc16(raw, len);
  raw[len++] = crc & 0xFF;
  raw[len++] = crc >> 8;
  // COBS encode straight onto the wire
  uint8_t block[255];
  uint8_t bl = 0;
  for (uint8_t i = 0; i < len; i++) {
    if (raw[i] == 0) {
      Serial.write(bl + 1);
      Serial.write(block, bl);
      bl = 0;
    } else {
      block[bl++] = raw[i];
      if (bl == 254) {
        Serial.write(0xFF);
        Serial.write(block, bl);
        bl = 0;
      }
    }
  }
  Serial.write(bl + 1);
  Serial.write(block, bl);
  Serial.write((uint8_t)0);
}

static void put16(uint8_t *p, uint16_t v) { p[0] = v & 0xFF; p[1] = v >> 8; }
static uint16_t get16(const uint8_t *p) { return (uint16_t)p[0] | ((uint16_t)p[1] << 8); }

static void sendReady(uint16_t seq) {
  uint8_t p[7];
  p[0] = PROTOCOL_VERSION;
  p[1] = N_PWM;
  p[2] = N_PRESSURE;
  put16(p + 3, watchdog_ms);
  put16(p + 5, FIRMWARE_VERSION);
  sendFrame(READY, seq, p, sizeof p);
}

static void sendStatus(uint16_t seq, uint8_t result) {
  uint8_t p[9 + 2 * N_PRESSURE];
  put16(p, seq);
  p[2] = result;
  p[3] = (outputs_off ? FLAG_OUTPUTS_OFF : 0) | (watchdog_latched ? FLAG_WATCHDOG_TRIPPED : 0);
  put16(p + 4, rx_bad);
  put16(p + 6, rx_stale);
  p[8] = N_PRESSURE;
  for (uint8_t i = 0; i < N_PRESSURE; i++) put16(p + 9 + 2 * i, pressure_adc[i]);
  sendFrame(STATUS, seq, p, sizeof p);
}

// ---- outputs ------------------------------------------------------------------------------------
static void allOff() {
  pcaAllOff();
  for (uint8_t i = 0; i < N_PWM; i++) pwm_counts[i] = 0;
  for (uint8_t i = 0; i < N_PRESSURE; i++) { setpoints[i] = 0; *SETPOINT_OCR[i] = 0; }
  outputs_off = true;
}

static bool seqNewer(uint16_t a, uint16_t b) {
  uint16_t d = a - b;
  return d != 0 && d < 0x8000;
}

static void handleSetOutputs(uint16_t seq, const uint8_t *p, uint8_t n) {
  if (n < 2 * N_PWM + 1) { sendStatus(seq, RESULT_BAD_LENGTH); return; }
  uint8_t np = p[2 * N_PWM];
  if (np > MAX_PRESSURE_CHANNELS || n != 2 * N_PWM + 1 + 2 * np || np != N_PRESSURE) {
    sendStatus(seq, RESULT_BAD_LENGTH);
    return;
  }
  if (have_seq && !seqNewer(seq, last_seq)) {  // reordered / duplicated: never apply
    rx_stale++;
    sendStatus(seq, RESULT_STALE_SEQ);
    return;
  }
  bool bad = false;
  for (uint8_t i = 0; i < N_PWM; i++) bad |= get16(p + 2 * i) > PWM_MAX_COUNT;
  for (uint8_t i = 0; i < N_PRESSURE; i++) bad |= get16(p + 2 * N_PWM + 1 + 2 * i) > SETPOINT_MAX_COUNT;
  have_seq = true;
  last_seq = seq;
  if (bad) {  // the host is confused: refuse and go safe
    allOff();
    sendStatus(seq, RESULT_OUT_OF_RANGE);
    return;
  }
  bool any = false;
  for (uint8_t i = 0; i < N_PWM; i++) {
    uint16_t c = get16(p + 2 * i);
    if (c != pwm_counts[i] || outputs_off) pcaSetChannel(i, c);
    pwm_counts[i] = c;
    any |= c != 0;
  }
  for (uint8_t i = 0; i < N_PRESSURE; i++) {
    uint16_t c = get16(p + 2 * N_PWM + 1 + 2 * i);
    setpoints[i] = c;
    *SETPOINT_OCR[i] = c;
    any |= c != 0;
  }
  outputs_off = !any;
  watchdog_latched = false;
  last_valid_ms = millis();  // only an applied new set-point feeds the watchdog
  sendStatus(seq, RESULT_OK);
}

static void handleFrame(const uint8_t *raw, uint8_t n) {
  uint8_t version = raw[0], type = raw[1];
  uint16_t seq = get16(raw + 2);
  const uint8_t *payload = raw + 4;
  uint8_t plen = n - 6;
  if (type == HELLO) {  // answered in any version: READY tells the host ours
    have_seq = false;    // a new host session: its sequence numbers begin afresh
    sendReady(seq);      // (does not feed the watchdog)
    return;
  }
  if (version != PROTOCOL_VERSION) { sendStatus(seq, RESULT_BAD_VERSION); return; }
  switch (type) {
    case GET_STATUS: sendStatus(seq, RESULT_OK); break;
    case ALL_OFF: allOff(); sendStatus(seq, RESULT_OK); break;  // obeyed whatever its seq
    case SET_OUTPUTS: handleSetOutputs(seq, payload, plen); break;
    case SET_WATCHDOG: {
      if (plen != 2) { sendStatus(seq, RESULT_BAD_LENGTH); break; }
      uint16_t ms = get16(payload);
      if (ms < WATCHDOG_MIN_MS || ms > WATCHDOG_MAX_MS) { sendStatus(seq, RESULT_OUT_OF_RANGE); break; }
      watchdog_ms = ms;
      sendStatus(seq, RESULT_OK);
      break;
    }
    default: sendStatus(seq, RESULT_UNKNOWN_TYPE); break;
  }
}

static void onBlock() {
  uint8_t raw[MAX_FRAME];
  int n = cobsDecode(rxbuf, rxlen, raw, sizeof raw);
  if (n < 6) { rx_bad++; return; }                    // COBS error or shorter than header+crc
  uint16_t crc = get16(raw + n - 2);
  if (crc16(raw, n - 2) != crc) { rx_bad++; return; }
  handleFrame(raw, (uint8_t)n);
}

static void pollSerial() {
  while (Serial.available() > 0) {
    uint8_t b = Serial.read();
    if (b == 0) {
      if (!rx_discarding && rxlen > 0) onBlock();
      rx_discarding = false;
      rxlen = 0;
    } else if (!rx_discarding) {
      if (rxlen >= MAX_ENCODED) {  // no delimiter for too long: drop until the next 0x00
        rx_bad++;
        rx_discarding = true;
        rxlen = 0;
      } else {
        rxbuf[rxlen++] = b;
      }
    }
  }
}

static void setupSetpointTimers() {
  // Fast PWM, TOP = ICRn (mode 14), no prescaler, non-inverting on A/B/C: 16 MHz / 4096.
  TCCR1A = _BV(COM1A1) | _BV(COM1B1) | _BV(COM1C1) | _BV(WGM11);
  TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10);
  ICR1 = SETPOINT_MAX_COUNT;
  TCCR3A = _BV(COM3A1) | _BV(COM3B1) | _BV(COM3C1) | _BV(WGM31);
  TCCR3B = _BV(WGM33) | _BV(WGM32) | _BV(CS30);
  ICR3 = SETPOINT_MAX_COUNT;
  TCCR4A = _BV(COM4A1) | _BV(COM4B1) | _BV(WGM41);
  TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS40);
  ICR4 = SETPOINT_MAX_COUNT;
  for (uint8_t i = 0; i < N_PRESSURE; i++) { *SETPOINT_OCR[i] = 0; pinMode(SETPOINT_PIN[i], OUTPUT); }
}

void setup() {
  // WDRF set (after a watchdog reset) forces WDE on: clear it first, or wdt_disable() fails and
  // the board keeps resetting.
  MCUSR &= ~_BV(WDRF);
  wdt_disable();
  pinMode(OE_PIN, OUTPUT);
  digitalWrite(OE_PIN, HIGH);          // outputs disabled until the PCA9685 is known off
  Wire.begin();
  Wire.setClock(400000);
  pcaBegin(1000);
  setupSetpointTimers();
  allOff();
  digitalWrite(OE_PIN, LOW);
  for (uint8_t i = 0; i < N_PRESSURE; i++) pressure_adc[i] = analogRead(MONITOR_PIN[i]);
  Serial.begin(1000000);               // exact on 16 MHz with U2X
  last_valid_ms = millis();
  wdt_enable(WDTO_250MS);
  sendReady(0);
}

void loop() {
  wdt_reset();
  pollSerial();
  // one regulator monitor per pass (analogRead takes ~0.11 ms), so replies are never held up
  pressure_adc[adc_next] = analogRead(MONITOR_PIN[adc_next]);
  adc_next = (adc_next + 1) % N_PRESSURE;
  if (!outputs_off && (uint32_t)(millis() - last_valid_ms) > watchdog_ms) {
    allOff();
    watchdog_latched = true;
    uint8_t p[2];
    put16(p, last_seq);
    sendFrame(WATCHDOG, last_seq, p, 2);
  }
}
