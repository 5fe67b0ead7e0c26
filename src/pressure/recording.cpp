// CSV and HDF5 (C API) pressure recordings.
#include "clap/pressure/recording.h"

#include <hdf5.h>

#include <cstddef>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace clap::pressure {
namespace {

constexpr const char* kCsvHeader = "host_time_s,board_time_us,seq,adc,voltage_v,regime,flags";
constexpr const char* kDataset = "/pressure/samples";

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

enum class Format { kCsv, kHdf5 };
Format format_of(const std::string& path) {
  if (ends_with(path, ".csv")) return Format::kCsv;
  if (ends_with(path, ".h5") || ends_with(path, ".hdf5")) return Format::kHdf5;
  throw std::runtime_error("recording '" + path + "': unknown extension (use .csv, .h5 or .hdf5)");
}

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("recording '" + path + "': " + what);
}

TimedSample from_fields(double host, std::int64_t board_us, long seq, long adc, long regime, long flags,
                        const std::string& path, std::size_t row) {
  if (seq < 0 || seq > 0xFFFF || adc < 0 || adc > static_cast<long>(CLAP_ADC_MAX) || regime < 0 ||
      regime > CLAP_REGIME_UNKNOWN || flags < 0 || flags > 0xFF || board_us < 0) {
    fail(path, "row " + std::to_string(row) + " has a field out of range");
  }
  TimedSample t;
  t.host_time_s = host;
  t.sample.seq = static_cast<std::uint16_t>(seq);
  t.sample.board_time_us = board_us;
  t.sample.t_us = static_cast<std::uint32_t>(board_us & 0xFFFFFFFF);
  t.sample.adc = static_cast<std::uint16_t>(adc);
  t.sample.voltage_uv = clap_adc_to_uv(t.sample.adc);  // voltage is derived, never trusted from the file
  t.sample.regime = static_cast<ContactRegime>(regime);
  t.sample.flags = static_cast<std::uint8_t>(flags);
  return t;
}

void write_csv(const std::string& path, const std::vector<TimedSample>& samples) {
  std::ofstream out(path);
  if (!out) fail(path, "cannot open for writing");
  out << kCsvHeader << '\n' << std::setprecision(17);
  for (const auto& t : samples) {
    const auto& s = t.sample;
    out << t.host_time_s << ',' << s.board_time_us << ',' << s.seq << ',' << s.adc << ','
        << std::setprecision(7) << s.voltage_uv * 1e-6 << std::setprecision(17) << ','
        << static_cast<int>(s.regime) << ',' << static_cast<int>(s.flags) << '\n';
  }
  if (!out) fail(path, "write failed");
}

std::vector<TimedSample> read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot open");
  std::string line;
  if (!std::getline(in, line) || line != kCsvHeader) fail(path, std::string("first line must be '") + kCsvHeader + "'");
  std::vector<TimedSample> out;
  std::size_t row = 0;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    std::istringstream ss(line);
    double host = 0, volt = 0;
    long long board = 0;
    long seq = 0, adc = 0, regime = 0, flags = 0;
    char c1, c2, c3, c4, c5, c6;
    if (!(ss >> host >> c1 >> board >> c2 >> seq >> c3 >> adc >> c4 >> volt >> c5 >> regime >> c6 >> flags) ||
        c1 != ',' || c2 != ',' || c3 != ',' || c4 != ',' || c5 != ',' || c6 != ',') {
      fail(path, "row " + std::to_string(row) + " is not 7 comma-separated numbers");
    }
    out.push_back(from_fields(host, board, seq, adc, regime, flags, path, row));
  }
  return out;
}

struct H5Row {
  double host_time_s;
  std::int64_t board_time_us;
  std::uint16_t seq;
  std::uint16_t adc;
  double voltage_v;
  std::uint8_t regime;
  std::uint8_t flags;
};

hid_t row_type() {
  const hid_t t = H5Tcreate(H5T_COMPOUND, sizeof(H5Row));
  H5Tinsert(t, "host_time_s", offsetof(H5Row, host_time_s), H5T_NATIVE_DOUBLE);
  H5Tinsert(t, "board_time_us", offsetof(H5Row, board_time_us), H5T_NATIVE_INT64);
  H5Tinsert(t, "seq", offsetof(H5Row, seq), H5T_NATIVE_UINT16);
  H5Tinsert(t, "adc", offsetof(H5Row, adc), H5T_NATIVE_UINT16);
  H5Tinsert(t, "voltage_v", offsetof(H5Row, voltage_v), H5T_NATIVE_DOUBLE);
  H5Tinsert(t, "regime", offsetof(H5Row, regime), H5T_NATIVE_UINT8);
  H5Tinsert(t, "flags", offsetof(H5Row, flags), H5T_NATIVE_UINT8);
  return t;
}

// Closes an HDF5 handle on scope exit.
struct H5Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~H5Handle() {
    if (id >= 0) close(id);
  }
};

void write_h5(const std::string& path, const std::vector<TimedSample>& samples) {
  std::vector<H5Row> rows;
  rows.reserve(samples.size());
  for (const auto& t : samples) {
    rows.push_back({t.host_time_s, t.sample.board_time_us, t.sample.seq, t.sample.adc, t.sample.voltage_uv * 1e-6,
                    static_cast<std::uint8_t>(t.sample.regime), t.sample.flags});
  }
  H5Handle file{H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) fail(path, "cannot create HDF5 file");
  H5Handle group{H5Gcreate2(file.id, "/pressure", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
  H5Handle type{row_type(), H5Tclose};
  const hsize_t dims[1] = {rows.size()};
  H5Handle space{H5Screate_simple(1, dims, nullptr), H5Sclose};
  H5Handle set{H5Dcreate2(file.id, kDataset, type.id, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose};
  if (group.id < 0 || set.id < 0) fail(path, "cannot create " + std::string(kDataset));
  if (!rows.empty() && H5Dwrite(set.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, rows.data()) < 0) {
    fail(path, "HDF5 write failed");
  }
  H5Handle str{H5Tcopy(H5T_C_S1), H5Tclose};
  const std::string fmt = "clap-pressure-1";
  H5Tset_size(str.id, fmt.size());
  H5Handle scalar{H5Screate(H5S_SCALAR), H5Sclose};
  H5Handle attr{H5Acreate2(set.id, "format", str.id, scalar.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
  if (attr.id < 0 || H5Awrite(attr.id, str.id, fmt.c_str()) < 0) fail(path, "cannot write the format attribute");
}

std::vector<TimedSample> read_h5(const std::string& path) {
  H5E_auto2_t old_fn;
  void* old_data;
  H5Eget_auto2(H5E_DEFAULT, &old_fn, &old_data);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // report errors ourselves, with the file's name
  struct Restore {
    H5E_auto2_t fn;
    void* data;
    ~Restore() { H5Eset_auto2(H5E_DEFAULT, fn, data); }
  } restore{old_fn, old_data};

  H5Handle file{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) fail(path, "cannot open as HDF5");
  H5Handle set{H5Dopen2(file.id, kDataset, H5P_DEFAULT), H5Dclose};
  if (set.id < 0) fail(path, std::string("has no dataset ") + kDataset);
  H5Handle space{H5Dget_space(set.id), H5Sclose};
  if (H5Sget_simple_extent_ndims(space.id) != 1) fail(path, std::string(kDataset) + " must be one-dimensional");
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space.id, &n, nullptr);
  H5Handle type{row_type(), H5Tclose};
  std::vector<H5Row> rows(n);
  // H5Dread converts by member name: a missing field is an error here.
  if (n > 0 && H5Dread(set.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, rows.data()) < 0) {
    fail(path, std::string(kDataset) + " lacks a field (host_time_s, board_time_us, seq, adc, voltage_v, regime, flags)");
  }
  std::vector<TimedSample> out;
  out.reserve(n);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    out.push_back(from_fields(r.host_time_s, r.board_time_us, r.seq, r.adc, r.regime, r.flags, path, i + 1));
  }
  return out;
}

}  // namespace

void write_recording(const std::string& path, const std::vector<TimedSample>& samples) {
  if (format_of(path) == Format::kCsv) {
    write_csv(path, samples);
  } else {
    write_h5(path, samples);
  }
}

std::vector<TimedSample> read_recording(const std::string& path) {
  return format_of(path) == Format::kCsv ? read_csv(path) : read_h5(path);
}

}  // namespace clap::pressure
