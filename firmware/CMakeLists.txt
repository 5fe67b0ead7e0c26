# Pressure-board firmware (ATmega328P, Arduino Uno R3), built with avr-gcc as
# part of the normal build when the AVR toolchain is present. Outputs:
#   ${CMAKE_BINARY_DIR}/firmware/pressure_board.elf / .hex   (target clap_firmware)
#   ${CMAKE_BINARY_DIR}/firmware/sketch/pressure_board/      (target pressure_board_sketch,
#      a self-contained Arduino IDE sketch folder with the shared headers copied in)
# CLAP_FIRMWARE_ELF / CLAP_FIRMWARE_HEX are exported for the simavr tests.

set(CLAP_FIRMWARE_ELF "" CACHE INTERNAL "")
set(CLAP_FIRMWARE_HEX "" CACHE INTERNAL "")
if(NOT CLAP_BUILD_FIRMWARE)
  return()
endif()

find_program(AVR_GCC avr-gcc)
find_program(AVR_OBJCOPY avr-objcopy)
find_program(AVR_SIZE avr-size)
if(NOT AVR_GCC OR NOT AVR_OBJCOPY)
  message(STATUS "avr-gcc not found: pressure-board firmware not built")
  return()
endif()

set(FW_DIR ${CMAKE_CURRENT_SOURCE_DIR}/pressure_board)
get_filename_component(CLAP_FW_INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/../include ABSOLUTE)
set(FW_OUT ${CMAKE_CURRENT_BINARY_DIR})
set(FW_ELF ${FW_OUT}/pressure_board.elf)
set(FW_HEX ${FW_OUT}/pressure_board.hex)
set(FW_SOURCES ${FW_DIR}/src/board.c)
set(FW_HEADERS ${FW_DIR}/src/board.h ${CLAP_FW_INCLUDE}/clap/pressure/regime.h
    ${CLAP_FW_INCLUDE}/clap/pressure/frame.h)
set(FW_FLAGS -mmcu=atmega328p -DF_CPU=16000000UL -Os -std=c99 -Wall -Wextra -Werror
    -ffunction-sections -fdata-sections -Wl,--gc-sections -I${CLAP_FW_INCLUDE})

add_custom_command(
  OUTPUT ${FW_ELF}
  COMMAND ${AVR_GCC} ${FW_FLAGS} -o ${FW_ELF} ${FW_SOURCES}
  DEPENDS ${FW_SOURCES} ${FW_HEADERS}
  COMMENT "avr-gcc: pressure_board.elf"
  VERBATIM)
add_custom_command(
  OUTPUT ${FW_HEX}
  COMMAND ${AVR_OBJCOPY} -O ihex -R .eeprom ${FW_ELF} ${FW_HEX}
  DEPENDS ${FW_ELF}
  COMMENT "avr-objcopy: pressure_board.hex"
  VERBATIM)
add_custom_target(clap_firmware ALL DEPENDS ${FW_ELF} ${FW_HEX})

set(SKETCH ${FW_OUT}/sketch/pressure_board)
add_custom_target(pressure_board_sketch
  COMMAND ${CMAKE_COMMAND} -E make_directory ${SKETCH}/src/clap/pressure
  COMMAND ${CMAKE_COMMAND} -E copy ${FW_DIR}/pressure_board.ino ${SKETCH}/
  COMMAND ${CMAKE_COMMAND} -E copy ${FW_DIR}/src/board.c ${FW_DIR}/src/board.h ${SKETCH}/src/
  COMMAND ${CMAKE_COMMAND} -E copy ${CLAP_FW_INCLUDE}/clap/pressure/regime.h
          ${CLAP_FW_INCLUDE}/clap/pressure/frame.h ${SKETCH}/src/clap/pressure/
  COMMENT "Arduino IDE sketch folder: ${SKETCH}"
  VERBATIM)

# The same sketch built against the Arduino AVR core (Debian arduino-core-avr),
# as the IDE would: the simavr tests run this image too.
set(CLAP_SKETCH_ELF "" CACHE INTERNAL "")
find_program(AVR_GXX avr-g++)
find_program(AVR_AR avr-ar)
set(ARDUINO_AVR_DIR /usr/share/arduino/hardware/arduino/avr CACHE PATH "Arduino AVR core (arduino-core-avr)")
if(AVR_GXX AND AVR_AR AND EXISTS ${ARDUINO_AVR_DIR}/cores/arduino/Arduino.h)
  set(SKETCH_ELF ${FW_OUT}/pressure_board_sketch.elf)
  add_custom_command(
    OUTPUT ${SKETCH_ELF}
    COMMAND ${CMAKE_COMMAND} -DAVR_GCC=${AVR_GCC} -DAVR_GXX=${AVR_GXX} -DAVR_AR=${AVR_AR}
            -DCORE=${ARDUINO_AVR_DIR}/cores/arduino -DVARIANT=${ARDUINO_AVR_DIR}/variants/standard
            -DSKETCH=${SKETCH} -DOUT=${SKETCH_ELF} -P ${CMAKE_CURRENT_SOURCE_DIR}/build_sketch.cmake
    DEPENDS pressure_board_sketch ${CMAKE_CURRENT_SOURCE_DIR}/build_sketch.cmake ${FW_SOURCES} ${FW_HEADERS}
            ${FW_DIR}/pressure_board.ino
    COMMENT "Arduino core build of the sketch: pressure_board_sketch.elf"
    VERBATIM)
  add_custom_target(clap_firmware_sketch ALL DEPENDS ${SKETCH_ELF})
  set(CLAP_SKETCH_ELF ${SKETCH_ELF} CACHE INTERNAL "")
endif()

set(CLAP_FIRMWARE_ELF ${FW_ELF} CACHE INTERNAL "")
set(CLAP_FIRMWARE_HEX ${FW_HEX} CACHE INTERNAL "")
