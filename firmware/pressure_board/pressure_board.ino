// Arduino IDE wrapper for the CLAP pressure board (Arduino Uno R3).
//
// The firmware proper is src/board.c; it uses Timer1, the ADC and USART0
// directly (not Serial or analogRead) so that the sampling clock is the
// crystal's, not loop()'s. Build the self-contained sketch folder with
//   cmake --build <build> --target pressure_board_sketch
// (it copies the shared headers include/clap/pressure/{regime,frame}.h into
// src/clap/pressure/ beside board.c), open it in the IDE and upload, or use
//   clap firmware flash --port /dev/ttyACM0
// with the .hex of the plain avr-gcc build.
#include "src/board.h"

void setup() { clap_board_init(); }

void loop() { clap_board_poll(); }
