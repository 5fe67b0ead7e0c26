/* The pressure board (Arduino Uno R3, ATmega328P at 16 MHz), Sec. III-A.
 *
 * Samples A0 at 300 Hz (Timer1 CTC interrupt starts each conversion) against
 * the internal 1.1 V reference, converts the count to microvolts
 * (clap_adc_to_uv), classifies it with eq. (1) through the shared
 * clap_classify_uv (include/clap/pressure/regime.h), applies the rail rule
 * (include/clap/pressure/frame.h) and streams one SAMPLE frame per sample at
 * 115200 baud. SET_THRESHOLDS command frames change tau_l/tau_h without
 * reflashing; accepted pairs persist in EEPROM and every change is echoed in
 * a STATUS frame (also sent once at boot).
 *
 * Two entry points so the same code serves the bare avr-gcc build (main() in
 * board.c) and the Arduino IDE sketch (setup()/loop() in pressure_board.ino). */
#ifndef CLAP_PRESSURE_BOARD_H_
#define CLAP_PRESSURE_BOARD_H_

#ifdef __cplusplus
extern "C" {
#endif

/* Configures USART0, ADC, Timer1 and loads thresholds from EEPROM; enables interrupts. */
void clap_board_init(void);

/* Drains pending samples into frames and handles command bytes; sleeps (idle)
 * when there is nothing to do. Call forever. */
void clap_board_poll(void);

#ifdef __cplusplus
}
#endif

#endif /* CLAP_PRESSURE_BOARD_H_ */
