/* Wire format between the pressure board (firmware/pressure_board) and the
 * host (src/pressure). Plain C99, compiled by avr-gcc for the ATmega328P and
 * by the host compiler, so both sides pack, unpack and check frames with the
 * same code. All multi-byte fields are little-endian on the wire.
 *
 * Every frame, in both directions:
 *
 *   offset  size  field
 *   0       1     sync 0xA5
 *   1       1     sync 0x5A
 *   2       1     type   (clap_frame_type)
 *   3       1     len    payload length in bytes, <= CLAP_FRAME_MAX_PAYLOAD
 *   4       len   payload
 *   4+len   2     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over type, len, payload
 *
 * Board -> host:
 *   SAMPLE (len 10): seq u16, t_us u32 (board clock, microseconds, wraps every
 *                    ~71.6 min), adc u16 (raw 10-bit count, 1.1 V internal
 *                    reference), regime u8 (clap_regime, eq. 1), flags u8.
 *   STATUS (len 11): tau_l i32 uV, tau_h i32 uV, result u8 (clap_status_result),
 *                    source u8 (clap_threshold_source), firmware version u8.
 * Host -> board:
 *   SET_THRESHOLDS (len 8): tau_l i32 uV, tau_h i32 uV; validated with
 *                    clap_thresholds_valid, stored in EEPROM, answered by STATUS.
 *   GET_STATUS (len 0): answered by STATUS.
 */
#ifndef CLAP_PRESSURE_FRAME_H_
#define CLAP_PRESSURE_FRAME_H_

#include <stddef.h>
#include <stdint.h>

#include "regime.h" /* same directory: also resolves inside the Arduino sketch copy */

#ifdef __cplusplus
extern "C" {
#endif

#define CLAP_FRAME_SYNC0 0xA5u
#define CLAP_FRAME_SYNC1 0x5Au
#define CLAP_FRAME_HEADER_BYTES 4u
#define CLAP_FRAME_CRC_BYTES 2u
#define CLAP_FRAME_MAX_PAYLOAD 16u
#define CLAP_FRAME_MAX_BYTES (CLAP_FRAME_HEADER_BYTES + CLAP_FRAME_MAX_PAYLOAD + CLAP_FRAME_CRC_BYTES)

#define CLAP_FIRMWARE_VERSION 1u
#define CLAP_BOARD_BAUD 115200UL
#define CLAP_BOARD_SAMPLE_HZ 300u

typedef enum {
  CLAP_FRAME_SAMPLE = 0x01,
  CLAP_FRAME_STATUS = 0x02,
  CLAP_FRAME_SET_THRESHOLDS = 0x10,
  CLAP_FRAME_GET_STATUS = 0x11
} clap_frame_type;

#define CLAP_SAMPLE_PAYLOAD 10u
#define CLAP_STATUS_PAYLOAD 11u
#define CLAP_SET_THRESHOLDS_PAYLOAD 8u

/* SAMPLE flags. The rail rule (firmware/pressure_board/src/board.c):
 * a sealed line sits a few counts above 0 (~0.004 V = ~4 counts), so a count
 * of exactly 0 or 1023 says the input is at or beyond an ADC rail (sensor
 * unplugged, shorted, or the front end saturated): the true voltage is unknown.
 * Every such sample carries AT_RAIL and regime UNKNOWN (never "sealed"); once
 * CLAP_RAIL_RUN consecutive samples sit on a rail, RAIL_FAULT is also set
 * until a sample leaves the rail. */
#define CLAP_FLAG_AT_RAIL 0x01u
#define CLAP_FLAG_RAIL_FAULT 0x02u
#define CLAP_FLAG_OVERRUN 0x04u /* samples were dropped before this one (seq jumps) */
#define CLAP_RAIL_RUN 8u        /* 8 samples = 26.7 ms at 300 Hz */

#define CLAP_ADC_MAX 1023u
#define CLAP_ADC_VREF_UV 1100000UL /* internal 1.1 V reference */

typedef enum { CLAP_STATUS_REPORT = 0, CLAP_STATUS_ACCEPTED = 1, CLAP_STATUS_REJECTED = 2 } clap_status_result;
typedef enum { CLAP_THRESHOLDS_DEFAULT = 0, CLAP_THRESHOLDS_EEPROM = 1 } clap_threshold_source;

typedef struct {
  uint16_t seq;
  uint32_t t_us;
  uint16_t adc;
  uint8_t regime; /* clap_regime */
  uint8_t flags;
} clap_sample_frame;

typedef struct {
  clap_thresholds thresholds;
  uint8_t result; /* clap_status_result */
  uint8_t source; /* clap_threshold_source */
  uint8_t version;
} clap_status_frame;

/* ATmega328P datasheet: V_in = ADC * V_ref / 1024. Integer microvolts so the
 * board and the host agree bit for bit; 1023 * 1.1e6 fits in 32 bits. */
static inline int32_t clap_adc_to_uv(uint16_t adc) {
  return (int32_t)(((uint32_t)adc * CLAP_ADC_VREF_UV) >> 10);
}

static inline int clap_adc_at_rail(uint16_t adc) { return adc == 0 || adc >= CLAP_ADC_MAX; }

/* CRC-16/CCITT-FALSE, bitwise (small on the AVR; the host decodes ~10^7 frames/s anyway). */
static inline uint16_t clap_crc16_update(uint16_t crc, uint8_t byte) {
  uint8_t i;
  crc ^= (uint16_t)((uint16_t)byte << 8);
  for (i = 0; i < 8; ++i) crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
  return crc;
}

static inline uint16_t clap_crc16(const uint8_t* data, size_t n) {
  uint16_t crc = 0xFFFFu;
  size_t i;
  for (i = 0; i < n; ++i) crc = clap_crc16_update(crc, data[i]);
  return crc;
}

static inline void clap_put_u16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)(v >> 8);
}
static inline void clap_put_u32(uint8_t* p, uint32_t v) {
  p[0] = (uint8_t)(v & 0xFFu);
  p[1] = (uint8_t)((v >> 8) & 0xFFu);
  p[2] = (uint8_t)((v >> 16) & 0xFFu);
  p[3] = (uint8_t)(v >> 24);
}
static inline uint16_t clap_get_u16(const uint8_t* p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline uint32_t clap_get_u32(const uint8_t* p) {
  return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* Writes a complete frame (sync, header, payload, CRC) into out, which must
 * hold CLAP_FRAME_HEADER_BYTES + len + CLAP_FRAME_CRC_BYTES bytes. Returns the
 * frame length, or 0 if len exceeds CLAP_FRAME_MAX_PAYLOAD. */
static inline size_t clap_frame_pack(uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* out) {
  uint16_t crc;
  uint8_t i;
  if (len > CLAP_FRAME_MAX_PAYLOAD) return 0;
  out[0] = CLAP_FRAME_SYNC0;
  out[1] = CLAP_FRAME_SYNC1;
  out[2] = type;
  out[3] = len;
  for (i = 0; i < len; ++i) out[4 + i] = payload[i];
  crc = clap_crc16(out + 2, (size_t)len + 2u);
  clap_put_u16(out + 4 + len, crc);
  return (size_t)len + CLAP_FRAME_HEADER_BYTES + CLAP_FRAME_CRC_BYTES;
}

static inline size_t clap_pack_sample(const clap_sample_frame* s, uint8_t* out) {
  uint8_t p[CLAP_SAMPLE_PAYLOAD];
  clap_put_u16(p, s->seq);
  clap_put_u32(p + 2, s->t_us);
  clap_put_u16(p + 6, s->adc);
  p[8] = s->regime;
  p[9] = s->flags;
  return clap_frame_pack(CLAP_FRAME_SAMPLE, p, CLAP_SAMPLE_PAYLOAD, out);
}

static inline void clap_unpack_sample(const uint8_t* p, clap_sample_frame* s) {
  s->seq = clap_get_u16(p);
  s->t_us = clap_get_u32(p + 2);
  s->adc = clap_get_u16(p + 6);
  s->regime = p[8];
  s->flags = p[9];
}

static inline size_t clap_pack_status(const clap_status_frame* s, uint8_t* out) {
  uint8_t p[CLAP_STATUS_PAYLOAD];
  clap_put_u32(p, (uint32_t)s->thresholds.tau_low_uv);
  clap_put_u32(p + 4, (uint32_t)s->thresholds.tau_high_uv);
  p[8] = s->result;
  p[9] = s->source;
  p[10] = s->version;
  return clap_frame_pack(CLAP_FRAME_STATUS, p, CLAP_STATUS_PAYLOAD, out);
}

static inline void clap_unpack_status(const uint8_t* p, clap_status_frame* s) {
  s->thresholds.tau_low_uv = (int32_t)clap_get_u32(p);
  s->thresholds.tau_high_uv = (int32_t)clap_get_u32(p + 4);
  s->result = p[8];
  s->source = p[9];
  s->version = p[10];
}

static inline size_t clap_pack_set_thresholds(const clap_thresholds* t, uint8_t* out) {
  uint8_t p[CLAP_SET_THRESHOLDS_PAYLOAD];
  clap_put_u32(p, (uint32_t)t->tau_low_uv);
  clap_put_u32(p + 4, (uint32_t)t->tau_high_uv);
  return clap_frame_pack(CLAP_FRAME_SET_THRESHOLDS, p, CLAP_SET_THRESHOLDS_PAYLOAD, out);
}

static inline void clap_unpack_thresholds(const uint8_t* p, clap_thresholds* t) {
  t->tau_low_uv = (int32_t)clap_get_u32(p);
  t->tau_high_uv = (int32_t)clap_get_u32(p + 4);
}

#ifdef __cplusplus
}
#endif

#endif /* CLAP_PRESSURE_FRAME_H_ */
