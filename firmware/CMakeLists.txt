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

set(CLAP_FIRMWARE_ELF ${FW_ELF} CACHE INTERNAL "")
set(CLAP_FIRMWARE_HEX ${FW_HEX} CACHE INTERNAL "")
