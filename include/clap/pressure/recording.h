// Pressure recordings: one row per board sample with its host receive time.
// Two formats chosen by extension: ".csv" (text, header line
// `host_time_s,board_time_us,seq,adc,voltage_v,regime,flags`) and ".h5" /
// ".hdf5" (dataset /pressure/samples, a compound of the same fields, and the
// attribute `format` = "clap-pressure-1"). Readers check columns and types
// and throw std::runtime_error naming the file and the problem.
#pragma once

#include <string>
#include <vector>

#include "clap/pressure/serial_reader.h"

namespace clap::pressure {

void write_recording(const std::string& path, const std::vector<TimedSample>& samples);
std::vector<TimedSample> read_recording(const std::string& path);

}  // namespace clap::pressure
