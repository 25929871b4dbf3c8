// safetensors.cpp: the validating safetensors parser, the decoder and the atomic writer.
//
// Every size that comes from the input is checked before it is used as an index, an offset or an
// allocation size; arithmetic on such sizes is overflow-checked.
#include "nn/safetensors.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <unordered_set>

PONY_NS_BEGIN

static_assert(std::endian::native == std::endian::little, "safetensors: only little-endian hosts are supported");

namespace {

using json = nlohmann::json;

struct DTypeInfo {
  DType dtype;
  const char* name;
  int size;
};
constexpr DTypeInfo kDTypes[] = {
    {DType::BOOL, "BOOL", 1}, {DType::U8, "U8", 1},     {DType::I8, "I8", 1},     {DType::F8_E5M2, "F8_E5M2", 1},
    {DType::F8_E4M3, "F8_E4M3", 1}, {DType::I16, "I16", 2}, {DType::U16, "U16", 2}, {DType::F16, "F16", 2},
    {DType::BF16, "BF16", 2}, {DType::I32, "I32", 4},   {DType::U32, "U32", 4},   {DType::F32, "F32", 4},
    {DType::F64, "F64", 8},   {DType::I64, "I64", 8},   {DType::U64, "U64", 8},
};

// Names from a malformed file may be long or binary: keep messages short and printable.
std::string printable(std::string_view s) {
  std::string out = "'";
  const size_t n = std::min<size_t>(s.size(), 80);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 32 && c < 127) {
      out += static_cast<char>(c);
    } else {
      static const char* hex = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    }
  }
  if (s.size() > n) out += "...";
  return out + "'";
}

uint64_t read_le64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// A JSON value as a non-negative integer that fits in int64, or nullopt.
std::optional<uint64_t> as_count(const json& v) {
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u > static_cast<uint64_t>(INT64_MAX)) return std::nullopt;
    return u;
  }
  if (v.is_number_integer()) {
    const int64_t i = v.get<int64_t>();
    if (i < 0) return std::nullopt;
    return static_cast<uint64_t>(i);
  }
  return std::nullopt;
}

std::string describe(const json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 40) + "...";
  return std::string(v.type_name()) + " " + s;
}

// Nesting deeper than this cannot be a safetensors header.
constexpr int kMaxDepth = 8;

void check_floating(const std::string& source, const SafeTensorEntry& e) {
  const DType d = e.dtype;
  PONY_CHECK(d == DType::F32 || d == DType::F64 || d == DType::F16 || d == DType::BF16, "safetensors '", source,
             "': tensor ", printable(e.name), ": field 'dtype': ", dtype_name(d),
             " cannot be read as floating point (F32, F64, F16 and BF16 can)");
}

}  // namespace

const char* dtype_name(DType d) {
  for (const auto& i : kDTypes)
    if (i.dtype == d) return i.name;
  return "?";
}

int dtype_size(DType d) {
  for (const auto& i : kDTypes)
    if (i.dtype == d) return i.size;
  return 0;
}

std::optional<DType> dtype_from_name(std::string_view name) {
  for (const auto& i : kDTypes)
    if (name == i.name) return i.dtype;
  return std::nullopt;
}

float f16_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  if (exp == 0) {
    // Zero or subnormal: mant * 2^-24, exact in float.
    const float mag = std::ldexp(static_cast<float>(mant), -24);
    return sign ? -mag : mag;
  }
  uint32_t bits;
  if (exp == 31)
    bits = sign | 0x7f800000u | (mant << 13);  // inf, or NaN keeping its payload
  else
    bits = sign | ((exp + 112u) << 23) | (mant << 13);
  return std::bit_cast<float>(bits);
}

float bf16_to_float(uint16_t bits) { return std::bit_cast<float>(static_cast<uint32_t>(bits) << 16); }

int64_t SafeTensorEntry::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;  // validated not to overflow when parsed
  return n;
}

// ---- reading ----

SafeTensors SafeTensors::load(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  PONY_CHECK(fd >= 0, "safetensors '", path, "': cannot open: ", std::strerror(errno));
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  struct stat st;
  PONY_CHECK(::fstat(fd, &st) == 0, "safetensors '", path, "': cannot stat: ", std::strerror(errno));
  PONY_CHECK(S_ISREG(st.st_mode), "safetensors '", path, "': not a regular file");
  std::vector<uint8_t> bytes(static_cast<size_t>(st.st_size));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t r = ::read(fd, bytes.data() + done, bytes.size() - done);
    if (r < 0 && errno == EINTR) continue;
    PONY_CHECK(r >= 0, "safetensors '", path, "': read failed: ", std::strerror(errno));
    PONY_CHECK(r > 0, "safetensors '", path, "': file shrank while being read (", done, " of ", bytes.size(),
               " bytes)");
    done += static_cast<size_t>(r);
  }
  return parse(std::move(bytes), path);
}

SafeTensors SafeTensors::parse(std::span<const uint8_t> bytes, std::string source) {
  return parse(std::vector<uint8_t>(bytes.begin(), bytes.end()), std::move(source));
}

SafeTensors SafeTensors::parse(std::vector<uint8_t>&& bytes, std::string source) {
  SafeTensors st;
  st.source_ = std::move(source);
  st.bytes_ = std::move(bytes);
  st.parse_header();
  return st;
}

void SafeTensors::parse_header() {
  const std::string src = "safetensors '" + source_ + "': ";
  const uint64_t size = bytes_.size();
  PONY_CHECK(size >= 8, src, "file is ", size, " bytes, too short for the 8-byte header length (truncated?)");
  const uint64_t n = read_le64(bytes_.data());
  PONY_CHECK(n <= kMaxHeaderBytes, src, "header length ", n, " exceeds the limit of ", kMaxHeaderBytes, " bytes");
  PONY_CHECK(n <= size - 8, src, "header length ", n, " exceeds the file size ", size,
             " minus 8 (truncated or corrupt file)");
  data_start_ = 8 + n;
  const uint64_t data_size = size - data_start_;

  // Duplicate keys are an error (nlohmann would silently keep the last); one key set per open
  // object. The callback also bounds nesting.
  std::vector<std::unordered_set<std::string>> open_keys;
  const json::parser_callback_t cb = [&](int depth, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        PONY_CHECK(depth < kMaxDepth, src, "header JSON nests deeper than ", kMaxDepth, " levels");
        if (event == json::parse_event_t::object_start) open_keys.emplace_back();
        break;
      case json::parse_event_t::object_end:
        if (!open_keys.empty()) open_keys.pop_back();
        break;
      case json::parse_event_t::key: {
        const std::string& k = parsed.get_ref<const std::string&>();
        if (!open_keys.empty() && !open_keys.back().insert(k).second) {
          if (depth == 1) throw_error(src, "tensor ", printable(k), ": name appears twice in the header");
          throw_error(src, "header: key ", printable(k), " appears twice in one object");
        }
        break;
      }
      default:
        break;
    }
    return true;
  };
  json header;
  try {
    const char* b = reinterpret_cast<const char*>(bytes_.data() + 8);
    header = json::parse(b, b + n, cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
  } catch (const json::exception& e) {
    throw_error(src, "header is not valid JSON: ", e.what());
  }
  PONY_CHECK(header.is_object(), src, "header must be a JSON object, got ", header.type_name());

  entries_.reserve(header.size());
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const json& v = it.value();
    if (name == "__metadata__") {
      PONY_CHECK(v.is_object(), src, "field '__metadata__' must be an object of strings, got ", v.type_name());
      for (auto m = v.begin(); m != v.end(); ++m) {
        PONY_CHECK(m.value().is_string(), src, "field '__metadata__': value of ", printable(m.key()),
                   " must be a string, got ", describe(m.value()));
        metadata_.emplace(m.key(), m.value().get<std::string>());
      }
      continue;
    }
    const std::string t = src + "tensor " + printable(name) + ": ";
    PONY_CHECK(!name.empty(), src, "a tensor has an empty name");
    PONY_CHECK(v.is_object(), t, "entry must be an object, got ", describe(v));
    SafeTensorEntry e;
    e.name = name;

    auto dt = v.find("dtype");
    PONY_CHECK(dt != v.end(), t, "missing field 'dtype'");
    PONY_CHECK(dt->is_string(), t, "field 'dtype' must be a string, got ", describe(*dt));
    const auto dtype = dtype_from_name(dt->get_ref<const std::string&>());
    PONY_CHECK(dtype.has_value(), t, "field 'dtype': unknown dtype ", printable(dt->get_ref<const std::string&>()));
    e.dtype = *dtype;

    auto sh = v.find("shape");
    PONY_CHECK(sh != v.end(), t, "missing field 'shape'");
    PONY_CHECK(sh->is_array(), t, "field 'shape' must be an array, got ", describe(*sh));
    uint64_t numel = 1;
    e.shape.reserve(sh->size());
    for (size_t k = 0; k < sh->size(); ++k) {
      const json& d = (*sh)[k];
      const auto c = as_count(d);
      PONY_CHECK(c.has_value(), t, "field 'shape': dim ", k, " must be a non-negative integer, got ", describe(d));
      PONY_CHECK(!__builtin_mul_overflow(numel, *c, &numel) && numel <= static_cast<uint64_t>(INT64_MAX), t,
                 "field 'shape': the product of the dims overflows");
      e.shape.push_back(static_cast<int64_t>(*c));
    }

    auto off = v.find("data_offsets");
    PONY_CHECK(off != v.end(), t, "missing field 'data_offsets'");
    PONY_CHECK(off->is_array() && off->size() == 2, t, "field 'data_offsets' must be an array [begin, end], got ",
               describe(*off));
    const auto b = as_count((*off)[0]);
    const auto en = as_count((*off)[1]);
    PONY_CHECK(b.has_value() && en.has_value(), t, "field 'data_offsets' must hold two non-negative integers, got ",
               describe(*off));
    e.begin = *b;
    e.end = *en;
    PONY_CHECK(e.begin <= e.end, t, "field 'data_offsets': begin ", e.begin, " is after end ", e.end);
    PONY_CHECK(e.end <= data_size, t, "field 'data_offsets': end ", e.end, " is beyond the data section of ",
               data_size, " bytes");
    uint64_t nbytes = 0;
    PONY_CHECK(!__builtin_mul_overflow(numel, static_cast<uint64_t>(dtype_size(e.dtype)), &nbytes), t,
               "field 'shape': byte count overflows");
    PONY_CHECK(nbytes == e.end - e.begin, t, "field 'data_offsets': ", e.end - e.begin, " bytes, but shape [",
               [&] {
                 std::string s;
                 for (size_t k = 0; k < e.shape.size(); ++k) s += (k ? ", " : "") + std::to_string(e.shape[k]);
                 return s;
               }(),
               "] of ", dtype_name(e.dtype), " needs ", nbytes);
    entries_.push_back(std::move(e));
  }

  std::sort(entries_.begin(), entries_.end(), [](const SafeTensorEntry& a, const SafeTensorEntry& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  // Empty tensors occupy no bytes and cannot overlap anything.
  const SafeTensorEntry* last = nullptr;  // the non-empty entry reaching furthest so far
  for (const SafeTensorEntry& e : entries_) {
    if (e.begin == e.end) continue;
    PONY_CHECK(!last || e.begin >= last->end, src, "tensor ", printable(e.name), ": field 'data_offsets': bytes [",
               e.begin, ", ", e.end, ") overlap tensor ", printable(last->name), " [", last->begin, ", ",
               last->end, ")");
    if (!last || e.end > last->end) last = &e;
  }
  for (size_t i = 0; i < entries_.size(); ++i) index_.emplace(entries_[i].name, i);
}

const std::string& SafeTensors::metadata(const std::string& key) const {
  auto it = metadata_.find(key);
  PONY_CHECK(it != metadata_.end(), "safetensors '", source_, "': missing metadata key ", printable(key));
  return it->second;
}

const SafeTensorEntry* SafeTensors::find(std::string_view name) const {
  auto it = index_.find(name);
  return it == index_.end() ? nullptr : &entries_[it->second];
}

const SafeTensorEntry& SafeTensors::entry(std::string_view name) const {
  const SafeTensorEntry* e = find(name);
  PONY_CHECK(e, "safetensors '", source_, "': no tensor named ", printable(name));
  return *e;
}

std::span<const uint8_t> SafeTensors::raw(std::string_view name) const {
  const SafeTensorEntry& e = entry(name);
  return {bytes_.data() + data_start_ + e.begin, static_cast<size_t>(e.end - e.begin)};
}

void SafeTensors::read_into(std::string_view name, std::span<real> out) const {
  const SafeTensorEntry& e = entry(name);
  const int64_t n = e.numel();
  PONY_CHECK(static_cast<int64_t>(out.size()) == n, "safetensors '", source_, "': tensor ", printable(name), " has ", n,
             " elements, the destination ", out.size());
  check_floating(source_, e);
  if (n == 0) return;  // out.data() may be null
  const uint8_t* p = bytes_.data() + data_start_ + e.begin;
  switch (e.dtype) {
    case DType::F32:
      if constexpr (std::is_same_v<real, float>) {
        std::memcpy(out.data(), p, static_cast<size_t>(n) * 4);
      } else {
        for (int64_t i = 0; i < n; ++i) {
          float f;
          std::memcpy(&f, p + 4 * i, 4);
          out[static_cast<size_t>(i)] = static_cast<real>(f);
        }
      }
      break;
    case DType::F64:
      for (int64_t i = 0; i < n; ++i) {
        double d;
        std::memcpy(&d, p + 8 * i, 8);
        out[static_cast<size_t>(i)] = static_cast<real>(d);
      }
      break;
    case DType::F16:
    case DType::BF16: {
      const bool half = e.dtype == DType::F16;
      for (int64_t i = 0; i < n; ++i) {
        const uint16_t bits = static_cast<uint16_t>(p[2 * i] | (p[2 * i + 1] << 8));
        out[static_cast<size_t>(i)] = static_cast<real>(half ? f16_to_float(bits) : bf16_to_float(bits));
      }
      break;
    }
    default:
      break;  // excluded above
  }
}

Tensor SafeTensors::tensor(std::string_view name) const {
  const SafeTensorEntry& e = entry(name);
  PONY_CHECK(e.shape.size() <= static_cast<size_t>(Shape::kMaxDims), "safetensors '", source_, "': tensor ",
             printable(name), ": field 'shape': ", e.shape.size(), " dims, at most ", Shape::kMaxDims, " supported");
  for (int64_t d : e.shape)
    PONY_CHECK(d <= INT32_MAX, "safetensors '", source_, "': tensor ", printable(name), ": field 'shape': dim ", d,
               " too large");
  check_floating(source_, e);  // before allocating
  Tensor t{Shape(std::span<const int64_t>(e.shape))};
  read_into(name, t.values());
  return t;
}

// ---- writing ----

void SafeTensorsWriter::add(std::string name, const Shape& shape, std::span<const real> data, DType dtype) {
  PONY_CHECK(!name.empty(), "SafeTensorsWriter: empty tensor name");
  PONY_CHECK(name != "__metadata__", "SafeTensorsWriter: '__metadata__' is reserved");
  PONY_CHECK(dtype == DType::F32 || dtype == DType::F64, "SafeTensorsWriter: tensor ", printable(name),
             ": cannot write ", dtype_name(dtype), " (F32 and F64 can be written)");
  PONY_CHECK(static_cast<int64_t>(data.size()) == shape.numel(), "SafeTensorsWriter: tensor ", printable(name),
             ": shape ", shape.str(), " but ", data.size(), " values");
  for (const Item& it : tensors_)
    PONY_CHECK(it.name != name, "SafeTensorsWriter: duplicate tensor name ", printable(name));
  tensors_.push_back({std::move(name), shape, data, dtype});
}

void SafeTensorsWriter::set_metadata(const std::string& key, std::string value) {
  for (auto& kv : metadata_)
    if (kv.first == key) {
      kv.second = std::move(value);
      return;
    }
  metadata_.emplace_back(key, std::move(value));
}

std::string SafeTensorsWriter::header() const {
  nlohmann::ordered_json h = nlohmann::ordered_json::object();
  if (!metadata_.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (const auto& kv : metadata_) m[kv.first] = kv.second;
    h["__metadata__"] = std::move(m);
  }
  uint64_t offset = 0;
  for (const Item& it : tensors_) {
    nlohmann::ordered_json shape = nlohmann::ordered_json::array();
    for (int i = 0; i < it.shape.ndim; ++i) shape.push_back(it.shape.dims[i]);
    const uint64_t bytes = static_cast<uint64_t>(it.data.size()) * static_cast<uint64_t>(dtype_size(it.dtype));
    h[it.name] = {{"dtype", dtype_name(it.dtype)}, {"shape", shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string s;
  try {
    s = h.dump();
  } catch (const nlohmann::json::exception&) {
    throw_error("SafeTensorsWriter: a tensor name or metadata string is not valid UTF-8");
  }
  // Pad with spaces (valid JSON whitespace) so the data section starts 8-byte aligned.
  s.append((8 - s.size() % 8) % 8, ' ');
  return s;
}

namespace {

// Streams the file through `emit(const void*, size_t)`: header length, header, data. Conversions
// to the stored dtype go through a fixed-size buffer.
template <class Emit, class Items>
void serialize(const std::string& header, const Items& items, Emit&& emit) {
  uint8_t len[8];
  uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) len[i] = static_cast<uint8_t>(n >> (8 * i));
  emit(len, 8);
  emit(header.data(), header.size());
  constexpr size_t kChunk = 1 << 14;
  for (const auto& it : items) {
    const bool f32 = it.dtype == DType::F32;
    if ((f32 && std::is_same_v<real, float>) || (!f32 && std::is_same_v<real, double>)) {
      emit(it.data.data(), it.data.size_bytes());
      continue;
    }
    std::vector<uint8_t> buf(kChunk * 8);
    for (size_t b = 0; b < it.data.size(); b += kChunk) {
      const size_t e = std::min(it.data.size(), b + kChunk);
      for (size_t i = b; i < e; ++i) {
        if (f32) {
          const float f = static_cast<float>(it.data[i]);
          std::memcpy(buf.data() + 4 * (i - b), &f, 4);
        } else {
          const double d = static_cast<double>(it.data[i]);
          std::memcpy(buf.data() + 8 * (i - b), &d, 8);
        }
      }
      emit(buf.data(), (e - b) * (f32 ? 4 : 8));
    }
  }
}

std::atomic<uint64_t> g_temp_counter{0};

}  // namespace

std::vector<uint8_t> SafeTensorsWriter::to_bytes() const {
  std::vector<uint8_t> out;
  serialize(header(), tensors_, [&](const void* p, size_t n) {
    const uint8_t* b = static_cast<const uint8_t*>(p);
    out.insert(out.end(), b, b + n);
  });
  return out;
}

void SafeTensorsWriter::write(const std::string& path) const {
  const std::string h = header();
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(g_temp_counter++);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  PONY_CHECK(fd >= 0, "safetensors: cannot write '", path, "': cannot create temporary '", tmp, "': ",
             std::strerror(errno));
  auto fail = [&](const char* what, int err, bool close_fd) {
    if (close_fd) ::close(fd);
    ::unlink(tmp.c_str());
    throw_error("safetensors: cannot write '", path, "': ", what, ": ", std::strerror(err),
                " (the previous file, if any, is unchanged)");
  };
  int write_errno = 0;
  serialize(h, tensors_, [&](const void* p, size_t n) {
    const char* b = static_cast<const char*>(p);
    while (n > 0 && write_errno == 0) {
      const ssize_t w = ::write(fd, b, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        write_errno = w < 0 ? errno : EIO;
        return;
      }
      b += w;
      n -= static_cast<size_t>(w);
    }
  });
  if (write_errno) fail("write failed", write_errno, true);
  if (::fsync(fd) != 0) fail("fsync failed", errno, true);
  if (::close(fd) != 0) fail("close failed", errno, false);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("rename failed", errno, false);
  // Make the rename itself durable; failure here leaves a complete file, so it is not an error.
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

PONY_NS_END
