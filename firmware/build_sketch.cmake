# cmake -P script: compiles the Arduino IDE sketch folder (SKETCH) the way the
# IDE does for an Uno -- the Arduino AVR core into an archive, the .ino as C++
# with <Arduino.h> prepended, the sketch's src/ files -- and links OUT (.elf).
# It proves the sketch wrapper builds and, under simavr, behaves like the
# bare firmware. Inputs: AVR_GCC, AVR_GXX, AVR_AR, CORE, VARIANT, SKETCH, OUT.
set(work ${OUT}.d)
file(REMOVE_RECURSE ${work})
file(MAKE_DIRECTORY ${work}/core)
set(flags -mmcu=atmega328p -DF_CPU=16000000UL -DARDUINO=10813 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR -Os
    -ffunction-sections -fdata-sections -I${CORE} -I${VARIANT} -DDECIMAL_DIG=__DECIMAL_DIG__)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "sketch build failed: ${ARGN}\n${err}")
  endif()
endfunction()

file(GLOB core_c ${CORE}/*.c)
file(GLOB core_cpp ${CORE}/*.cpp)
file(GLOB core_s ${CORE}/*.S)
set(objs)
foreach(f IN LISTS core_c core_s)
  get_filename_component(n ${f} NAME)
  run(${AVR_GCC} ${flags} -c ${f} -o ${work}/core/${n}.o)
  list(APPEND objs ${work}/core/${n}.o)
endforeach()
foreach(f IN LISTS core_cpp)
  get_filename_component(n ${f} NAME)
  run(${AVR_GXX} ${flags} -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -c ${f} -o ${work}/core/${n}.o)
  list(APPEND objs ${work}/core/${n}.o)
endforeach()
run(${AVR_AR} rcs ${work}/core.a ${objs})

# The IDE compiles the sketch in a copy of its folder, so relative includes resolve there.
file(COPY ${SKETCH}/ DESTINATION ${work}/sketch)
file(READ ${work}/sketch/pressure_board.ino ino)
file(WRITE ${work}/sketch/pressure_board.ino.cpp "#include <Arduino.h>\n${ino}")
run(${AVR_GXX} ${flags} -std=gnu++11 -fno-exceptions -c ${work}/sketch/pressure_board.ino.cpp -o ${work}/sketch.o)
file(GLOB_RECURSE sketch_c ${work}/sketch/src/*.c)
set(sobjs ${work}/sketch.o)
foreach(f IN LISTS sketch_c)
  get_filename_component(n ${f} NAME)
  run(${AVR_GCC} ${flags} -std=c99 -Wall -Wextra -Werror -c ${f} -o ${work}/${n}.o)
  list(APPEND sobjs ${work}/${n}.o)
endforeach()
run(${AVR_GCC} -mmcu=atmega328p -Os -Wl,--gc-sections -o ${OUT} ${sobjs} ${work}/core.a -lm)
