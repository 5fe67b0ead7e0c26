// HDF5 (C API) reading and writing of one episode per file. The layout is the
// ALOHA/ACT one (FACTS §5) so h5py and openpi's converter read it; CLAP's
// extra fields sit beside it (see episode_io.h). Reading trusts nothing: every
// dataset's class, element size, rank and dimensions are checked before a
// byte is read, and any HDF5 failure becomes an EpisodeFormatError naming the
// file and the object.
#include "clap/data/episode_io.h"
#include "clap/sim/camera_geometry.h"

#include <hdf5.h>

#include <cstring>
#include <mutex>
#include <optional>
#include <vector>

#include "clap/common/files.h"
#include "clap/data/manifest.h"

namespace clap::data {
namespace fs = std::filesystem;

namespace {

constexpr int kFormatVersion = 1;
constexpr int kDeflateLevel = 1;  // renders compress well already at the fastest level

// HDF5 prints its own error stack to stderr by default; our errors name the
// problem instead. Done once per process.
void silence_hdf5() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

// One closer per kind of HDF5 handle.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      close_ = o.close_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0 && close_) close_(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  herr_t (*close_)(hid_t) = nullptr;
};

// --------------------------------------------------------------------------
// Writing
// --------------------------------------------------------------------------

class Writer {
 public:
  explicit Writer(const fs::path& path) : path_(path) {
    file_ = Handle(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    check(file_.valid(), "cannot create the file");
  }

  void group(const char* name) {
    Handle g(H5Gcreate2(file_.get(), name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    check(g.valid(), std::string("cannot create group ") + name);
  }

  // A dataset of `dims` elements of `type` from `data` (may be null when empty).
  void dataset(const std::string& name, hid_t type, const std::vector<hsize_t>& dims,
               const void* data, const std::vector<hsize_t>& chunk = {}) {
    Handle space(H5Screate_simple(int(dims.size()), dims.data(), nullptr), H5Sclose);
    check(space.valid(), "cannot make dataspace for " + name);
    Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    bool empty = false;
    for (hsize_t d : dims) empty |= (d == 0);
    if (!chunk.empty() && !empty) {
      check(H5Pset_chunk(dcpl.get(), int(chunk.size()), chunk.data()) >= 0, "chunk " + name);
      if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
        check(H5Pset_deflate(dcpl.get(), kDeflateLevel) >= 0, "deflate " + name);
      }
    }
    Handle ds(H5Dcreate2(file_.get(), name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(),
                         H5P_DEFAULT),
              H5Dclose);
    check(ds.valid(), "cannot create dataset " + name);
    if (!empty) {
      check(H5Dwrite(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0,
            "cannot write dataset " + name);
    }
  }

  void attr_string(const char* name, const std::string& value) {
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle a(H5Acreate2(file_.get(), name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
             H5Aclose);
    check(a.valid(), std::string("cannot create attribute ") + name);
    const char* p = value.c_str();
    check(H5Awrite(a.get(), type.get(), &p) >= 0, std::string("cannot write attribute ") + name);
  }

  template <typename T>
  void attr_scalar(const char* name, hid_t type, T value) {
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle a(H5Acreate2(file_.get(), name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
             H5Aclose);
    check(a.valid(), std::string("cannot create attribute ") + name);
    check(H5Awrite(a.get(), type, &value) >= 0, std::string("cannot write attribute ") + name);
  }

  void close() {
    check(H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) >= 0, "cannot flush");
    file_.reset();
  }

 private:
  fs::path path_;
  Handle file_;
  void check(bool ok, const std::string& what) const {
    if (!ok) throw std::runtime_error("write_episode " + path_.string() + ": " + what);
  }
};

// Lengths that must agree before anything touches the disk.
void validate_for_write(const Episode& e) {
  const std::size_t T = e.length();
  auto need = [&](std::size_t n, const char* field) {
    if (n != T) {
      throw std::invalid_argument(std::string("write_episode: field ") + field + " has " +
                                  std::to_string(n) + " entries, qpos has " + std::to_string(T));
    }
  };
  if (T == 0) throw std::invalid_argument("write_episode: episode has no frames");
  need(e.time_s.size(), "time_s");
  need(e.action_arm.size(), "action_arm");
  need(e.action_suction.size(), "action_suction");
  need(e.suction_command.size(), "suction_command");
  need(e.contact_regime.size(), "contact_regime");
  need(e.u.size(), "u");
  for (const auto& [cam, seq] : e.images) {
    if (seq.width <= 0 || seq.height <= 0 ||
        seq.frames.size() != T * std::size_t(seq.width) * seq.height * 3) {
      throw std::invalid_argument("write_episode: camera " + cam + " has " +
                                  std::to_string(seq.frames.size()) + " bytes, expected " +
                                  std::to_string(T) + " frames of " + std::to_string(seq.width) +
                                  "x" + std::to_string(seq.height) + "x3");
    }
  }
  if (!e.privileged_state.empty()) {
    need(e.privileged_state.size(), "privileged_state");
    const std::size_t n = e.privileged_state.front().size();
    for (const auto& row : e.privileged_state) {
      if (row.size() != n || n == 0)
        throw std::invalid_argument("write_episode: privileged_state rows differ in width");
    }
  }
  const auto& p = e.pressure;
  if (p.voltage_v.size() != p.t_us.size() || p.regime.size() != p.t_us.size()) {
    throw std::invalid_argument("write_episode: pressure stream fields differ in length");
  }
}

void write_file(const fs::path& tmp, const Episode& e) {
  const hsize_t T = e.length();
  Writer w(tmp);
  w.group("/observations");
  w.group("/observations/images");
  w.group("/pressure");

  std::vector<double> qpos(T * kNumArmJoints);
  std::vector<double> action(T * (kNumArmJoints + 1));
  for (hsize_t t = 0; t < T; ++t) {
    for (int j = 0; j < kNumArmJoints; ++j) {
      qpos[t * kNumArmJoints + j] = e.qpos[t][j];
      action[t * (kNumArmJoints + 1) + j] = e.action_arm[t][j];
    }
    action[t * (kNumArmJoints + 1) + kNumArmJoints] = double(e.action_suction[t]);
  }
  w.dataset("/observations/qpos", H5T_NATIVE_DOUBLE, {T, hsize_t(kNumArmJoints)}, qpos.data());
  w.dataset("/action", H5T_NATIVE_DOUBLE, {T, hsize_t(kNumArmJoints + 1)}, action.data());
  w.dataset("/observations/time_s", H5T_NATIVE_DOUBLE, {T}, e.time_s.data());
  w.dataset("/observations/suction_command", H5T_NATIVE_UINT8, {T}, e.suction_command.data());
  w.dataset("/observations/contact_regime", H5T_NATIVE_UINT8, {T}, e.contact_regime.data());
  w.dataset("/observations/u", H5T_NATIVE_FLOAT, {T}, e.u.data());
  for (const auto& [cam, seq] : e.images) {
    const hsize_t H = hsize_t(seq.height), W = hsize_t(seq.width);
    // One frame a chunk, as ALOHA does: a training loader reads single frames.
    w.dataset("/observations/images/" + cam, H5T_NATIVE_UINT8, {T, H, W, 3}, seq.frames.data(),
              {1, H, W, 3});
  }
  if (!e.privileged_state.empty()) {
    const hsize_t n = e.privileged_state.front().size();
    std::vector<float> flat;
    flat.reserve(T * n);
    for (const auto& row : e.privileged_state) flat.insert(flat.end(), row.begin(), row.end());
    w.dataset("/observations/privileged", H5T_NATIVE_FLOAT, {T, n}, flat.data());
  }
  const hsize_t P = e.pressure.t_us.size();
  w.dataset("/pressure/t_us", H5T_NATIVE_INT64, {P}, e.pressure.t_us.data());
  w.dataset("/pressure/voltage", H5T_NATIVE_FLOAT, {P}, e.pressure.voltage_v.data());
  w.dataset("/pressure/regime", H5T_NATIVE_UINT8, {P}, e.pressure.regime.data());

  const EpisodeMeta& m = e.meta;
  w.attr_scalar("format_version", H5T_NATIVE_INT32, std::int32_t(kFormatVersion));
  w.attr_string("task", m.task);
  w.attr_string("instruction", m.instruction);
  w.attr_string("direction", to_string(m.direction));
  w.attr_string("segment", to_string(m.segment));
  w.attr_string("placement", to_string(m.placement));
  w.attr_scalar("seed", H5T_NATIVE_UINT64, std::uint64_t(m.seed));
  w.attr_string("colours", m.colours);
  // ALOHA writes `sim` as a boolean; h5py reads this uint8 as 0/1.
  w.attr_scalar("sim", H5T_NATIVE_UINT8, std::uint8_t(m.sim ? 1 : 0));
  w.attr_scalar("reversed", H5T_NATIVE_UINT8, std::uint8_t(m.reversed ? 1 : 0));
  w.attr_string("software_version", m.software_version);
  // Written only for recordings with a fovea, so older readers see no change.
  if (m.fovea_zoom > 0) w.attr_scalar("fovea_zoom", H5T_NATIVE_DOUBLE, m.fovea_zoom);
  w.close();
}

// --------------------------------------------------------------------------
// Reading
// --------------------------------------------------------------------------

enum class Kind { kFloat, kUnsigned, kSigned };

struct Expect {
  Kind kind;
  std::size_t size;  // bytes per element
  const char* name;  // for messages: "f64", "u8", ...
};
constexpr Expect kF64{Kind::kFloat, 8, "f64"};
constexpr Expect kF32{Kind::kFloat, 4, "f32"};
constexpr Expect kU8{Kind::kUnsigned, 1, "u8"};
constexpr Expect kI64{Kind::kSigned, 8, "i64"};

class Reader {
 public:
  explicit Reader(const fs::path& path) : path_(path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) fail("file does not exist");
    if (H5Fis_hdf5(path.c_str()) <= 0) fail("not an HDF5 file (truncated or corrupt)");
    file_ = Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) fail("cannot open as HDF5 (truncated or corrupt)");
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw EpisodeFormatError("episode " + path_.string() + ": " + what);
  }

  bool exists(const std::string& name) const {
    // Walk the path one link at a time: H5Lexists on a/b/c fails if a/b is missing.
    std::string partial;
    std::size_t pos = 0;
    while (pos < name.size()) {
      std::size_t next = name.find('/', pos + 1);
      partial = name.substr(0, next);
      if (partial != "/" && H5Lexists(file_.get(), partial.c_str(), H5P_DEFAULT) <= 0) return false;
      if (next == std::string::npos) break;
      pos = next;
    }
    return true;
  }

  // Opens `name`, checks its element type against `expect`, returns its dims.
  Handle open(const std::string& name, const Expect& expect, std::vector<hsize_t>* dims) const {
    if (!exists(name)) fail("missing dataset " + name);
    Handle ds(H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) fail("cannot open dataset " + name);
    Handle type(H5Dget_type(ds.get()), H5Tclose);
    const H5T_class_t cls = H5Tget_class(type.get());
    bool ok = H5Tget_size(type.get()) == expect.size;
    if (expect.kind == Kind::kFloat) {
      ok = ok && cls == H5T_FLOAT;
    } else {
      ok = ok && cls == H5T_INTEGER &&
           (H5Tget_sign(type.get()) == H5T_SGN_NONE) == (expect.kind == Kind::kUnsigned);
    }
    if (!ok) fail("dataset " + name + " is not " + expect.name);
    Handle space(H5Dget_space(ds.get()), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0) fail("dataset " + name + " has no simple dataspace");
    dims->assign(std::size_t(rank), 0);
    H5Sget_simple_extent_dims(space.get(), dims->data(), nullptr);
    return ds;
  }

  // Reads a whole dataset whose shape must equal `shape` (0 in `shape` = any).
  template <typename T>
  std::vector<T> read(const std::string& name, const Expect& expect, hid_t mem_type,
                      const std::vector<hsize_t>& shape, std::vector<hsize_t>* got = nullptr) const {
    std::vector<hsize_t> dims;
    Handle ds = open(name, expect, &dims);
    std::string want = "(", have = "(";
    bool ok = dims.size() == shape.size();
    for (std::size_t i = 0; i < shape.size(); ++i) {
      want += (shape[i] ? std::to_string(shape[i]) : std::string("n")) + (i + 1 < shape.size() ? "," : "");
      if (ok && shape[i] != 0 && dims[i] != shape[i]) ok = false;
    }
    for (std::size_t i = 0; i < dims.size(); ++i)
      have += std::to_string(dims[i]) + (i + 1 < dims.size() ? "," : "");
    if (!ok) fail("dataset " + name + " has shape " + have + ") where " + want + ") is expected");
    std::size_t n = 1;
    for (hsize_t d : dims) n *= std::size_t(d);
    std::vector<T> out(n);
    if (n > 0 && H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
      fail("cannot read dataset " + name + " (truncated or corrupt)");
    }
    if (got) *got = dims;
    return out;
  }

  std::vector<hsize_t> dims_of(const std::string& name, const Expect& expect) const {
    std::vector<hsize_t> dims;
    open(name, expect, &dims);
    return dims;
  }

  std::vector<std::string> children(const std::string& group) const {
    std::vector<std::string> names;
    if (!exists(group)) return names;
    Handle g(H5Gopen2(file_.get(), group.c_str(), H5P_DEFAULT), H5Gclose);
    if (!g.valid()) fail("cannot open group " + group);
    H5G_info_t info;
    if (H5Gget_info(g.get(), &info) < 0) fail("cannot list group " + group);
    for (hsize_t i = 0; i < info.nlinks; ++i) {
      ssize_t len = H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0,
                                       H5P_DEFAULT);
      if (len < 0) fail("cannot list group " + group);
      std::string s(std::size_t(len) + 1, '\0');
      H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, s.data(), s.size(),
                         H5P_DEFAULT);
      s.resize(std::size_t(len));
      names.push_back(s);
    }
    return names;
  }

  Handle attr(const char* name) const {
    if (H5Aexists(file_.get(), name) <= 0) fail(std::string("missing attribute ") + name);
    Handle a(H5Aopen(file_.get(), name, H5P_DEFAULT), H5Aclose);
    if (!a.valid()) fail(std::string("cannot open attribute ") + name);
    return a;
  }

  std::string attr_string(const char* name) const {
    Handle a = attr(name);
    Handle type(H5Aget_type(a.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_STRING) fail(std::string("attribute ") + name + " is not a string");
    if (H5Tis_variable_str(type.get()) > 0) {
      Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mem.get(), H5T_VARIABLE);
      H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
      char* p = nullptr;
      if (H5Aread(a.get(), mem.get(), &p) < 0) fail(std::string("cannot read attribute ") + name);
      std::string s = p ? p : "";
      H5free_memory(p);
      return s;
    }
    const std::size_t n = H5Tget_size(type.get());
    std::string s(n, '\0');
    if (H5Aread(a.get(), type.get(), s.data()) < 0) fail(std::string("cannot read attribute ") + name);
    s.resize(std::strlen(s.c_str()));
    return s;
  }

  bool has_attr(const char* name) const { return H5Aexists(file_.get(), name) > 0; }

  double attr_double(const char* name) const {
    Handle a = attr(name);
    Handle type(H5Aget_type(a.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_FLOAT) fail(std::string("attribute ") + name + " is not a float");
    double v = 0;
    if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v) < 0) fail(std::string("cannot read attribute ") + name);
    return v;
  }

  template <typename T>
  T attr_int(const char* name, hid_t mem_type) const {
    Handle a = attr(name);
    Handle type(H5Aget_type(a.get()), H5Tclose);
    const H5T_class_t cls = H5Tget_class(type.get());
    // h5py writes Python booleans as an enum over int8; accept it for `sim`.
    if (cls != H5T_INTEGER && cls != H5T_ENUM) fail(std::string("attribute ") + name + " is not an integer");
    T v{};
    if (H5Aread(a.get(), mem_type, &v) < 0) fail(std::string("cannot read attribute ") + name);
    return v;
  }

 private:
  fs::path path_;
  Handle file_;
};

EpisodeMeta read_meta(const Reader& r) {
  EpisodeMeta m;
  const int version = r.attr_int<std::int32_t>("format_version", H5T_NATIVE_INT32);
  if (version != kFormatVersion) {
    r.fail("format_version " + std::to_string(version) + " is not the supported " +
           std::to_string(kFormatVersion));
  }
  m.task = r.attr_string("task");
  m.instruction = r.attr_string("instruction");
  const std::string dir = r.attr_string("direction");
  if (dir == "forward") m.direction = Direction::kForward;
  else if (dir == "reverse") m.direction = Direction::kReverse;
  else r.fail("attribute direction is '" + dir + "', expected forward or reverse");
  const std::string seg = r.attr_string("segment");
  if (seg == "full") m.segment = SegmentKind::kFull;
  else if (seg == "pick") m.segment = SegmentKind::kPick;
  else if (seg == "place") m.segment = SegmentKind::kPlace;
  else r.fail("attribute segment is '" + seg + "', expected full, pick or place");
  const std::string pl = r.attr_string("placement");
  if (pl == "centred") m.placement = ContactPlacement::kCentred;
  else if (pl == "off_centre") m.placement = ContactPlacement::kOffCentre;
  else r.fail("attribute placement is '" + pl + "', expected centred or off_centre");
  m.seed = r.attr_int<std::uint64_t>("seed", H5T_NATIVE_UINT64);
  m.colours = r.attr_string("colours");
  m.sim = r.attr_int<std::uint8_t>("sim", H5T_NATIVE_UINT8) != 0;
  m.reversed = r.attr_int<std::uint8_t>("reversed", H5T_NATIVE_UINT8) != 0;
  m.software_version = r.attr_string("software_version");
  if (r.has_attr("fovea_zoom")) {
    m.fovea_zoom = r.attr_double("fovea_zoom");
    if (m.fovea_zoom == 0.0 || !sim::is_valid_fovea_zoom(m.fovea_zoom))
      r.fail("attribute fovea_zoom is " + std::to_string(m.fovea_zoom) + ", expected 1..16");
  }
  return m;
}

void check_codes(const Reader& r, const std::vector<std::uint8_t>& v, const char* name,
                 std::uint8_t lo, std::uint8_t hi) {
  for (std::size_t t = 0; t < v.size(); ++t) {
    if (v[t] < lo || v[t] > hi) {
      r.fail(std::string("dataset ") + name + " holds " + std::to_string(v[t]) + " at frame " +
             std::to_string(t) + ", outside " + std::to_string(lo) + ".." + std::to_string(hi));
    }
  }
}

std::mutex& hdf5_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

void write_episode(const fs::path& path, const Episode& episode) {
  validate_for_write(episode);
  std::lock_guard lock(hdf5_mutex());
  silence_hdf5();
  write_atomically(path, [&](const fs::path& tmp) { write_file(tmp, episode); });
}

Episode read_episode(const fs::path& path) { return read_episode(path, ReadOptions{}); }

Episode read_episode(const fs::path& path, const ReadOptions& options) {
  std::lock_guard lock(hdf5_mutex());
  silence_hdf5();
  Reader r(path);
  Episode e;
  e.meta = read_meta(r);
  std::vector<hsize_t> dims;
  const auto qpos = r.read<double>("/observations/qpos", kF64, H5T_NATIVE_DOUBLE,
                                   {0, hsize_t(kNumArmJoints)}, &dims);
  const hsize_t T = dims[0];
  if (T == 0) r.fail("episode has no frames");
  const auto action = r.read<double>("/action", kF64, H5T_NATIVE_DOUBLE,
                                     {T, hsize_t(kNumArmJoints + 1)});
  e.qpos.resize(T);
  e.action_arm.resize(T);
  e.action_suction.resize(T);
  for (hsize_t t = 0; t < T; ++t) {
    for (int j = 0; j < kNumArmJoints; ++j) {
      e.qpos[t][j] = qpos[t * kNumArmJoints + j];
      e.action_arm[t][j] = action[t * (kNumArmJoints + 1) + j];
    }
    const double code = action[t * (kNumArmJoints + 1) + kNumArmJoints];
    if (code != 1.0 && code != 2.0) {
      r.fail("/action suction code at frame " + std::to_string(t) + " is " +
             std::to_string(code) + ", expected 1 or 2 (eq. 7)");
    }
    e.action_suction[t] = std::uint8_t(code);
  }
  e.time_s = r.read<double>("/observations/time_s", kF64, H5T_NATIVE_DOUBLE, {T});
  e.suction_command = r.read<std::uint8_t>("/observations/suction_command", kU8, H5T_NATIVE_UINT8, {T});
  check_codes(r, e.suction_command, "/observations/suction_command", 1, 2);
  e.contact_regime = r.read<std::uint8_t>("/observations/contact_regime", kU8, H5T_NATIVE_UINT8, {T});
  check_codes(r, e.contact_regime, "/observations/contact_regime", CLAP_REGIME_SEALED,
              CLAP_REGIME_UNKNOWN);
  e.u = r.read<float>("/observations/u", kF32, H5T_NATIVE_FLOAT, {T});
  for (const std::string& cam : r.children("/observations/images")) {
    const std::string name = "/observations/images/" + cam;
    std::vector<hsize_t> d;
    ImageSequence seq;
    if (!options.images) {
      d = r.dims_of(name, kU8);
      if (d.size() != 4 || d[0] != T || d[3] != 3) r.fail("dataset " + name + " is not (T, H, W, 3)");
      continue;
    }
    seq.frames = r.read<std::uint8_t>(name, kU8, H5T_NATIVE_UINT8, {T, 0, 0, 3}, &d);
    seq.height = int(d[1]);
    seq.width = int(d[2]);
    e.images[cam] = std::move(seq);
  }
  if (r.exists("/observations/privileged")) {
    std::vector<hsize_t> d;
    const auto flat = r.read<float>("/observations/privileged", kF32, H5T_NATIVE_FLOAT, {T, 0}, &d);
    const std::size_t n = d[1];
    e.privileged_state.resize(T);
    for (hsize_t t = 0; t < T; ++t)
      e.privileged_state[t].assign(flat.begin() + t * n, flat.begin() + (t + 1) * n);
  }
  std::vector<hsize_t> pd;
  e.pressure.t_us = r.read<std::int64_t>("/pressure/t_us", kI64, H5T_NATIVE_INT64, {0}, &pd);
  e.pressure.voltage_v = r.read<float>("/pressure/voltage", kF32, H5T_NATIVE_FLOAT, {pd[0]});
  e.pressure.regime = r.read<std::uint8_t>("/pressure/regime", kU8, H5T_NATIVE_UINT8, {pd[0]});
  check_codes(r, e.pressure.regime, "/pressure/regime", CLAP_REGIME_SEALED, CLAP_REGIME_UNKNOWN);
  return e;
}

EpisodeMeta read_episode_meta(const fs::path& path, std::size_t* length) {
  std::lock_guard lock(hdf5_mutex());
  silence_hdf5();
  Reader r(path);
  EpisodeMeta m = read_meta(r);
  if (length) {
    const auto dims = r.dims_of("/observations/qpos", kF64);
    if (dims.size() != 2 || dims[1] != hsize_t(kNumArmJoints))
      r.fail("dataset /observations/qpos is not (T, 6)");
    *length = std::size_t(dims[0]);
  }
  return m;
}

}  // namespace clap::data
