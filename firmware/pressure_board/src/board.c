/* Pressure-board firmware: how board.h's promises are kept.
 *
 * Interrupts do only what must happen at a fixed instant: TIMER1_COMPA stamps
 * the sample time and starts a conversion, ADC_vect queues the count, the
 * USART vectors move bytes. Classification, framing, command handling and
 * EEPROM writes run in the main loop, so a slow EEPROM write (~3.4 ms a byte
 * on the part) delays frames but never the sampling clock; the sample queue
 * holds 32 samples (107 ms) to absorb it. A sample that finds the queue full
 * is dropped and the next frame carries CLAP_FLAG_OVERRUN (its seq jumps). */
#include "board.h"

#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdint.h>

#include "clap/pressure/frame.h"
#include "clap/pressure/regime.h"

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

/* 16 MHz / 300 Hz = 53333.3 cycles; CTC with prescaler 1 counts OCR1A + 1. */
#define SAMPLE_PERIOD_CYCLES 53333UL
#define CYCLES_PER_US (F_CPU / 1000000UL)
#define PERIOD_WHOLE_US (SAMPLE_PERIOD_CYCLES / CYCLES_PER_US)     /* 3333 */
#define PERIOD_FRAC_CYCLES (SAMPLE_PERIOD_CYCLES % CYCLES_PER_US) /* 5 */

/* ---- board clock and sample queue (shared with ISRs) ---- */
typedef struct {
  uint16_t seq;
  uint32_t t_us;
  uint16_t adc;
} raw_sample;

#define SAMPLE_QUEUE 32u /* power of two */
static volatile raw_sample g_queue[SAMPLE_QUEUE];
static volatile uint8_t g_q_head, g_q_tail;
static volatile uint8_t g_overrun;
static volatile uint32_t g_clock_us;    /* board time of the latest tick */
static volatile uint8_t g_clock_frac;   /* leftover cycles (< 16) */
static volatile uint32_t g_pending_t_us; /* time stamp of the conversion in flight */
static volatile uint16_t g_next_seq;

ISR(TIMER1_COMPA_vect) {
  /* Exact board time in whole microseconds from the crystal: 3333 us plus
   * 5/16 us a tick, carried so no drift accumulates. */
  uint32_t t = g_clock_us + PERIOD_WHOLE_US;
  uint8_t f = (uint8_t)(g_clock_frac + PERIOD_FRAC_CYCLES);
  if (f >= CYCLES_PER_US) {
    f = (uint8_t)(f - CYCLES_PER_US);
    ++t;
  }
  g_clock_us = t;
  g_clock_frac = f;
  g_pending_t_us = t;
  ADCSRA |= _BV(ADSC);
}

ISR(ADC_vect) {
  uint16_t adc = ADC;
  uint16_t seq = g_next_seq++;
  uint8_t next = (uint8_t)((g_q_head + 1u) & (SAMPLE_QUEUE - 1u));
  if (next == g_q_tail) {
    g_overrun = 1;
    return;
  }
  g_queue[g_q_head].seq = seq;
  g_queue[g_q_head].t_us = g_pending_t_us;
  g_queue[g_q_head].adc = adc;
  g_q_head = next;
}

/* ---- UART: interrupt-driven rings ---- */
#define TX_RING 128u
#define RX_RING 32u
static volatile uint8_t g_tx[TX_RING];
static volatile uint8_t g_tx_head, g_tx_tail;
static volatile uint8_t g_rx[RX_RING];
static volatile uint8_t g_rx_head, g_rx_tail;

ISR(USART_UDRE_vect) {
  if (g_tx_head == g_tx_tail) {
    UCSR0B &= (uint8_t)~_BV(UDRIE0);
    return;
  }
  UDR0 = g_tx[g_tx_tail];
  g_tx_tail = (uint8_t)((g_tx_tail + 1u) & (TX_RING - 1u));
}

ISR(USART_RX_vect) {
  uint8_t b = UDR0;
  uint8_t next = (uint8_t)((g_rx_head + 1u) & (RX_RING - 1u));
  if (next != g_rx_tail) { /* a full ring drops the byte; the frame's CRC then fails */
    g_rx[g_rx_head] = b;
    g_rx_head = next;
  }
}

static void uart_write(const uint8_t* data, uint8_t n) {
  uint8_t i;
  for (i = 0; i < n; ++i) {
    uint8_t next = (uint8_t)((g_tx_head + 1u) & (TX_RING - 1u));
    while (next == g_tx_tail) {
    } /* ring full: the UDRE interrupt drains it */
    g_tx[g_tx_head] = data[i];
    g_tx_head = next;
    UCSR0B |= _BV(UDRIE0);
  }
}

static int uart_read(uint8_t* b) {
  int got = 0;
  cli();
  if (g_rx_head != g_rx_tail) {
    *b = g_rx[g_rx_tail];
    g_rx_tail = (uint8_t)((g_rx_tail + 1u) & (RX_RING - 1u));
    got = 1;
  }
  sei();
  return got;
}

/* ---- thresholds in EEPROM ---- */
#define EE_MAGIC 0xC1A9u
typedef struct {
  uint16_t magic;
  int32_t tau_low_uv;
  int32_t tau_high_uv;
  uint16_t crc;
} ee_record;

static ee_record EEMEM g_ee_record;
static clap_thresholds g_thresholds;
static uint8_t g_threshold_source;

static uint16_t record_crc(const ee_record* r) {
  return clap_crc16((const uint8_t*)r, sizeof(ee_record) - sizeof(uint16_t));
}

static void load_thresholds(void) {
  ee_record r;
  eeprom_read_block(&r, &g_ee_record, sizeof r);
  g_thresholds.tau_low_uv = r.tau_low_uv;
  g_thresholds.tau_high_uv = r.tau_high_uv;
  if (r.magic == EE_MAGIC && r.crc == record_crc(&r) && clap_thresholds_valid(&g_thresholds)) {
    g_threshold_source = CLAP_THRESHOLDS_EEPROM;
  } else { /* erased (0xFF) or corrupt EEPROM: the paper's defaults */
    g_thresholds = clap_default_thresholds();
    g_threshold_source = CLAP_THRESHOLDS_DEFAULT;
  }
}

static void store_thresholds(const clap_thresholds* t) {
  ee_record r;
  r.magic = EE_MAGIC;
  r.tau_low_uv = t->tau_low_uv;
  r.tau_high_uv = t->tau_high_uv;
  r.crc = record_crc(&r);
  eeprom_update_block(&r, &g_ee_record, sizeof r);
}

static void send_status(uint8_t result) {
  uint8_t out[CLAP_FRAME_MAX_BYTES];
  clap_status_frame s;
  s.thresholds = g_thresholds;
  s.result = result;
  s.source = g_threshold_source;
  s.version = CLAP_FIRMWARE_VERSION;
  uart_write(out, (uint8_t)clap_pack_status(&s, out));
}

/* ---- command frames (host -> board) ---- */
static uint8_t g_cmd[CLAP_FRAME_MAX_BYTES];
static uint8_t g_cmd_len;

static void handle_command(uint8_t type, const uint8_t* payload, uint8_t len) {
  if (type == CLAP_FRAME_SET_THRESHOLDS && len == CLAP_SET_THRESHOLDS_PAYLOAD) {
    clap_thresholds t;
    clap_unpack_thresholds(payload, &t);
    if (!clap_thresholds_valid(&t)) { /* reject tau_l >= tau_h (or tau_l <= 0) */
      send_status(CLAP_STATUS_REJECTED);
      return;
    }
    store_thresholds(&t);
    g_thresholds = t;
    g_threshold_source = CLAP_THRESHOLDS_EEPROM;
    send_status(CLAP_STATUS_ACCEPTED);
  } else if (type == CLAP_FRAME_GET_STATUS && len == 0) {
    send_status(CLAP_STATUS_REPORT);
  }
}

/* Byte-at-a-time: hunt for sync, read header, payload and CRC; any mismatch
 * restarts the hunt (commands are rare and the host re-sends if no STATUS). */
static void command_byte(uint8_t b) {
  if (g_cmd_len == 0) {
    if (b == CLAP_FRAME_SYNC0) g_cmd[g_cmd_len++] = b;
    return;
  }
  if (g_cmd_len == 1) {
    if (b == CLAP_FRAME_SYNC1) {
      g_cmd[g_cmd_len++] = b;
    } else {
      g_cmd_len = (b == CLAP_FRAME_SYNC0) ? 1 : 0;
    }
    return;
  }
  g_cmd[g_cmd_len++] = b;
  if (g_cmd_len == CLAP_FRAME_HEADER_BYTES && g_cmd[3] > CLAP_FRAME_MAX_PAYLOAD) {
    g_cmd_len = 0;
    return;
  }
  if (g_cmd_len >= CLAP_FRAME_HEADER_BYTES &&
      g_cmd_len == CLAP_FRAME_HEADER_BYTES + g_cmd[3] + CLAP_FRAME_CRC_BYTES) {
    uint8_t len = g_cmd[3];
    uint16_t crc = clap_crc16(g_cmd + 2, (size_t)len + 2u);
    if (crc == clap_get_u16(g_cmd + CLAP_FRAME_HEADER_BYTES + len)) {
      handle_command(g_cmd[2], g_cmd + CLAP_FRAME_HEADER_BYTES, len);
    }
    g_cmd_len = 0;
  }
}

/* ---- per-sample work: rail rule, eq. (1), frame ---- */
static uint8_t g_rail_run;

static void emit_sample(const raw_sample* s, uint8_t overrun) {
  uint8_t out[CLAP_FRAME_MAX_BYTES];
  clap_sample_frame f;
  f.seq = s->seq;
  f.t_us = s->t_us;
  f.adc = s->adc;
  f.flags = overrun ? CLAP_FLAG_OVERRUN : 0u;
  if (clap_adc_at_rail(s->adc)) {
    /* A rail count says only "at or beyond the rail": never classify it
     * (0 would otherwise read as sealed). */
    if (g_rail_run < 255u) ++g_rail_run;
    f.flags |= CLAP_FLAG_AT_RAIL;
    if (g_rail_run >= CLAP_RAIL_RUN) f.flags |= CLAP_FLAG_RAIL_FAULT;
    f.regime = CLAP_REGIME_UNKNOWN;
  } else {
    g_rail_run = 0;
    f.regime = (uint8_t)clap_classify_uv(clap_adc_to_uv(s->adc), &g_thresholds); /* eq. (1) */
  }
  uart_write(out, (uint8_t)clap_pack_sample(&f, out));
}

void clap_board_init(void) {
  cli();
  load_thresholds();

  /* USART0: 115200 baud with U2X (UBRR 16, +2.1 %, what the Uno's bootloader uses), 8N1. */
  UCSR0A = _BV(U2X0);
  UBRR0H = 0;
  UBRR0L = (uint8_t)((F_CPU / (8UL * CLAP_BOARD_BAUD)) - 1UL);
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);

  /* ADC: internal 1.1 V reference (REFS1:0 = 11), channel ADC0, prescaler
   * 128 (125 kHz, ~104 us a conversion), interrupt on completion. */
  ADMUX = _BV(REFS1) | _BV(REFS0);
  DIDR0 = _BV(ADC0D);
  ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
  ADCSRB = 0;

  /* Timer1: CTC on OCR1A, prescaler 1: 16e6 / 53333 = 300.002 Hz. */
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS10);
  OCR1A = (uint16_t)(SAMPLE_PERIOD_CYCLES - 1UL);
  TCNT1 = 0;
  TIMSK1 = _BV(OCIE1A);

  set_sleep_mode(SLEEP_MODE_IDLE);
  sei();
  send_status(CLAP_STATUS_REPORT);
}

void clap_board_poll(void) {
  uint8_t b;
  raw_sample s;
  uint8_t have = 0, overrun = 0;

  while (uart_read(&b)) command_byte(b);

  cli();
  if (g_q_tail != g_q_head) {
    s.seq = g_queue[g_q_tail].seq;
    s.t_us = g_queue[g_q_tail].t_us;
    s.adc = g_queue[g_q_tail].adc;
    g_q_tail = (uint8_t)((g_q_tail + 1u) & (SAMPLE_QUEUE - 1u));
    overrun = g_overrun;
    g_overrun = 0;
    have = 1;
  }
  if (!have && g_rx_head == g_rx_tail) {
    /* Nothing to do: idle until the next interrupt (sei; sleep is atomic). */
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
  }
  sei();
  if (have) emit_sample(&s, overrun);
}

#ifndef ARDUINO
int main(void) {
  clap_board_init();
  for (;;) clap_board_poll();
}
#endif
