#include "dense_volume.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <new>

#include <OpenImageIO/imageio.h>
#include <zlib.h>

#include "error.h"

namespace barcast {
namespace {

namespace fs = std::filesystem;

/// Bytes read from files can be anything: keep them printable and short in messages.
std::string clean(const std::string& text, std::size_t limit = 60) {
  std::string out;
  for (char ch : text) {
    unsigned char u = static_cast<unsigned char>(ch);
    out += (u < 32 || u >= 127) ? '?' : ch;
    if (out.size() >= limit) {
      out += "...";
      break;
    }
  }
  return out;
}

std::string quote(const std::string& text) {
  std::string out(1, '\'');
  out += clean(text);
  out += '\'';
  return out;
}

std::string lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

std::string trim(const std::string& text) {
  std::size_t b = 0, e = text.size();
  while (b < e && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(text[e - 1]))) --e;
  return text.substr(b, e - b);
}

std::vector<std::string> split_ws(const std::string& text) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    std::size_t b = i;
    while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i > b) out.push_back(text.substr(b, i - b));
  }
  return out;
}

std::string dims_text(const glm::ivec3& d) {
  return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

bool parse_int(const std::string& text, long long& out) {
  const char* b = text.data();
  const char* e = b + text.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && p == e && b != e;
}

bool parse_double(const std::string& text, double& out) {
  const char* b = text.data();
  const char* e = b + text.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && p == e && b != e;
}

constexpr long long kMaxDim = 1ll << 30;        // OpenVDB coordinates are 32-bit
constexpr std::uint64_t kMaxVoxels = 1ull << 40;  // 4 TB of floats: more is a corrupt header

/// The number of voxels of `dims`, checked (every size >= 1, at most kMaxDim, product at most
/// kMaxVoxels); `where` prefixes the message.
std::uint64_t voxel_count(const glm::ivec3& dims, const std::string& where) {
  for (int a = 0; a < 3; ++a)
    if (dims[a] < 1 || dims[a] > kMaxDim)
      throw Error(where + ": size " + std::to_string(dims[a]) + " is out of range (1.." + std::to_string(kMaxDim) + ")");
  std::uint64_t n = std::uint64_t(dims.x) * std::uint64_t(dims.y);
  if (n > kMaxVoxels / std::uint64_t(dims.z))
    throw Error(where + ": " + dims_text(dims) + " is more voxels than barcast reads (2^40)");
  return n * std::uint64_t(dims.z);
}

std::uint64_t file_size(const std::string& path) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw Error(path + ": no such file");
  if (fs::is_directory(st)) throw Error(path + ": is a directory, not a volume file");
  std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read (" + ec.message() + ")");
  return size;
}

void open_file(std::ifstream& is, const std::string& path) {
  is.open(path, std::ios::binary);
  if (!is) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
}

// ---- byte sources: a file from an offset, or a gzip stream in a file from an offset

struct ByteSource {
  virtual ~ByteSource() = default;
  /// Up to n bytes into dst; fewer only at the end of the data.
  virtual std::size_t read(unsigned char* dst, std::size_t n) = 0;
  /// After the last sample: an Error if the data is known to be incomplete (a gzip stream cut
  /// short after its samples, before its end).
  virtual void finish() {}
};

class FileSource : public ByteSource {
 public:
  FileSource(const std::string& path, std::uint64_t offset) {
    open_file(is_, path);
    is_.seekg(static_cast<std::streamoff>(offset));
    if (!is_) throw Error(path + ": cannot seek to byte offset " + std::to_string(offset));
  }
  std::size_t read(unsigned char* dst, std::size_t n) override {
    is_.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(n));
    return static_cast<std::size_t>(is_.gcount());
  }

 private:
  std::ifstream is_;
};

/// Inflates gzip (or zlib) data starting at `offset` of a file. Corrupt data is an Error naming the
/// compressed byte offset; data that ends early just gives fewer bytes.
class GzipSource : public ByteSource {
 public:
  GzipSource(const std::string& path, std::uint64_t offset, std::string label)
      : label_(std::move(label)), offset_(offset) {
    open_file(is_, path);
    is_.seekg(static_cast<std::streamoff>(offset));
    if (!is_) throw Error(label_ + ": cannot seek to byte offset " + std::to_string(offset));
    std::memset(&zs_, 0, sizeof zs_);
    if (inflateInit2(&zs_, 15 + 32) != Z_OK) throw Error(label_ + ": cannot start zlib");
    in_.resize(1 << 16);
  }
  ~GzipSource() override { inflateEnd(&zs_); }
  GzipSource(const GzipSource&) = delete;
  GzipSource& operator=(const GzipSource&) = delete;

  std::size_t read(unsigned char* dst, std::size_t n) override {
    zs_.next_out = dst;
    zs_.avail_out = static_cast<uInt>(n);
    while (zs_.avail_out > 0 && !ended_) {
      if (zs_.avail_in == 0) {
        is_.read(reinterpret_cast<char*>(in_.data()), static_cast<std::streamsize>(in_.size()));
        std::size_t got = static_cast<std::size_t>(is_.gcount());
        if (got == 0) break;  // compressed data ends: the caller sees a short read
        consumed_ += got;
        zs_.next_in = in_.data();
        zs_.avail_in = static_cast<uInt>(got);
      }
      int rc = inflate(&zs_, Z_NO_FLUSH);
      if (rc == Z_STREAM_END) {
        ended_ = true;
      } else if (rc != Z_OK && rc != Z_BUF_ERROR) {
        std::uint64_t at = offset_ + consumed_ - zs_.avail_in;
        throw Error(label_ + ": byte offset " + std::to_string(at) + ": corrupt gzip data (zlib: " +
                    clean(zs_.msg ? zs_.msg : "error " + std::to_string(rc)) + ")");
      }
    }
    return n - zs_.avail_out;
  }
  void finish() override {
    unsigned char scratch[4096];
    while (!ended_) {
      std::size_t got = read(scratch, sizeof scratch);
      if (got == 0 && !ended_)
        throw Error(label_ + ": gzip data is truncated (the stream has no end after its samples)");
    }
  }

 private:
  std::string label_;
  std::ifstream is_;
  std::uint64_t offset_, consumed_ = 0;
  z_stream zs_;
  std::vector<unsigned char> in_;
  bool ended_ = false;
};

bool is_gzip_file(const std::string& path, std::uint64_t offset = 0) {
  std::ifstream is;
  open_file(is, path);
  is.seekg(static_cast<std::streamoff>(offset));
  unsigned char m[2] = {0, 0};
  is.read(reinterpret_cast<char*>(m), 2);
  return is.gcount() == 2 && m[0] == 0x1f && m[1] == 0x8b;
}

/// Deflate expands at most about 1032:1; a header asking for more than that of a compressed
/// payload is corrupt (checked before allocating).
void check_gzip_bound(const std::string& label, std::uint64_t compressed, std::uint64_t needed) {
  const std::uint64_t most = compressed * 1032 + 4096;
  if (needed > most)
    throw Error(label + ": gzip data of " + std::to_string(compressed) + " bytes cannot hold the " +
                std::to_string(needed) + " bytes the header needs");
}

// ---- decoding samples

template <class U>
U load(const unsigned char* p, bool big) {
  U v = 0;
  for (std::size_t k = 0; k < sizeof(U); ++k) {
    U byte = big ? p[k] : p[sizeof(U) - 1 - k];
    v = static_cast<U>((v << 8) | byte);
  }
  return v;
}

void decode(const unsigned char* p, std::size_t n, SampleType type, bool big, float* out) {
  switch (type) {
    case SampleType::u8:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(p[i]);
      break;
    case SampleType::i8:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(static_cast<std::int8_t>(p[i]));
      break;
    case SampleType::u16:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(load<std::uint16_t>(p + 2 * i, big));
      break;
    case SampleType::i16:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(static_cast<std::int16_t>(load<std::uint16_t>(p + 2 * i, big)));
      break;
    case SampleType::u32:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(load<std::uint32_t>(p + 4 * i, big));
      break;
    case SampleType::i32:
      for (std::size_t i = 0; i < n; ++i) out[i] = float(static_cast<std::int32_t>(load<std::uint32_t>(p + 4 * i, big)));
      break;
    case SampleType::f32:
      for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t u = load<std::uint32_t>(p + 4 * i, big);
        float f;
        std::memcpy(&f, &u, 4);
        out[i] = f;
      }
      break;
    case SampleType::f64:
      for (std::size_t i = 0; i < n; ++i) {
        std::uint64_t u = load<std::uint64_t>(p + 8 * i, big);
        double d;
        std::memcpy(&d, &u, 8);
        out[i] = static_cast<float>(d);
      }
      break;
  }
}

/// Fills volume.values with dims product samples from `src`; a short read is an Error
/// "`label`: data ends after X of Y bytes". `dims` must have been checked by voxel_count.
void read_samples(ByteSource& src, DenseVolume& volume, bool big, const std::string& label) {
  const std::uint64_t count = std::uint64_t(volume.dims.x) * std::uint64_t(volume.dims.y) * std::uint64_t(volume.dims.z);
  const std::size_t size = sample_size(volume.source_type);
  volume.source_bytes = count * size;
  try {
    volume.values.resize(count);
  } catch (const std::bad_alloc&) {
    throw Error(label + ": out of memory for " + std::to_string(count) + " voxels");
  } catch (const std::length_error&) {
    throw Error(label + ": out of memory for " + std::to_string(count) + " voxels");
  }
  const std::size_t chunk = 1 << 16;
  std::vector<unsigned char> buffer(chunk * size);
  std::uint64_t done = 0;
  while (done < count) {
    std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(chunk, count - done));
    std::size_t got = src.read(buffer.data(), want * size);
    if (got < want * size)
      throw Error(label + ": data ends after " + std::to_string(done * size + got) + " of " +
                  std::to_string(count * size) + " bytes");
    decode(buffer.data(), want, volume.source_type, big, volume.values.data() + done);
    done += want;
  }
  src.finish();
}

// ---- NRRD

struct NrrdField {
  int line = 0;
  std::string value;
};

SampleType nrrd_type(const std::string& where, const std::string& text) {
  static const std::map<std::string, SampleType> types = {
      {"signed char", SampleType::i8}, {"int8", SampleType::i8}, {"int8_t", SampleType::i8},
      {"uchar", SampleType::u8}, {"unsigned char", SampleType::u8}, {"uint8", SampleType::u8},
      {"uint8_t", SampleType::u8},
      {"short", SampleType::i16}, {"short int", SampleType::i16}, {"signed short", SampleType::i16},
      {"signed short int", SampleType::i16}, {"int16", SampleType::i16}, {"int16_t", SampleType::i16},
      {"ushort", SampleType::u16}, {"unsigned short", SampleType::u16},
      {"unsigned short int", SampleType::u16}, {"uint16", SampleType::u16}, {"uint16_t", SampleType::u16},
      {"int", SampleType::i32}, {"signed int", SampleType::i32}, {"int32", SampleType::i32},
      {"int32_t", SampleType::i32},
      {"uint", SampleType::u32}, {"unsigned int", SampleType::u32}, {"uint32", SampleType::u32},
      {"uint32_t", SampleType::u32},
      {"float", SampleType::f32}, {"double", SampleType::f64}};
  auto it = types.find(lower(text));
  if (it == types.end())
    throw Error(where + ": unsupported type " + quote(text) +
                " (8, 16 and 32-bit integers, float and double are supported)");
  return it->second;
}

/// "(1.5, 0,0)" -> three numbers.
bool parse_vector(const std::string& text, glm::dvec3& out) {
  std::string t = trim(text);
  if (t.size() < 2 || t.front() != '(' || t.back() != ')') return false;
  t = t.substr(1, t.size() - 2);
  int n = 0;
  std::size_t b = 0;
  while (true) {
    std::size_t e = t.find(',', b);
    std::string part = trim(t.substr(b, e == std::string::npos ? std::string::npos : e - b));
    if (n >= 3 || !parse_double(part, out[n])) return false;
    ++n;
    if (e == std::string::npos) break;
    b = e + 1;
  }
  return n == 3;
}

/// The space directions' vectors: "(a,b,c) (d,e,f) (g,h,i)".
std::vector<std::string> split_vectors(const std::string& text) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i >= text.size()) break;
    std::size_t b = i;
    if (text[i] == '(') {
      std::size_t e = text.find(')', i);
      i = e == std::string::npos ? text.size() : e + 1;
    } else {
      while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    }
    out.push_back(text.substr(b, i - b));
  }
  return out;
}

/// Reverses the order of the voxels along axis `a`.
void flip_axis(DenseVolume& v, int a) {
  const std::size_t nx = std::size_t(v.dims.x), ny = std::size_t(v.dims.y), nz = std::size_t(v.dims.z);
  auto at = [&](std::size_t x, std::size_t y, std::size_t z) -> float& { return v.values[x + nx * (y + ny * z)]; };
  for (std::size_t z = 0; z < nz; ++z)
    for (std::size_t y = 0; y < ny; ++y)
      for (std::size_t x = 0; x < nx; ++x) {
        if (a == 0 && x < nx - 1 - x) std::swap(at(x, y, z), at(nx - 1 - x, y, z));
        if (a == 1 && y < ny - 1 - y) std::swap(at(x, y, z), at(x, ny - 1 - y, z));
        if (a == 2 && z < nz - 1 - z) std::swap(at(x, y, z), at(x, y, nz - 1 - z));
      }
}

// ---- .npy header: a Python dict literal

struct PyValue {
  enum Kind { string, boolean, tuple } kind = string;
  std::string text;
  bool flag = false;
  std::vector<long long> items;
};

class PyDictParser {
 public:
  PyDictParser(const std::string& text, std::string where) : t_(text), where_(std::move(where)) {}

  std::map<std::string, PyValue> parse() {
    std::map<std::string, PyValue> out;
    expect('{');
    while (true) {
      skip();
      if (peek() == '}') { ++i_; break; }
      std::string key = string_literal();
      expect(':');
      PyValue value = parse_value();
      if (out.count(key)) fail("key " + quote(key) + " given twice");
      out[key] = value;
      skip();
      if (peek() == ',') { ++i_; continue; }
      expect('}');
      break;
    }
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& what) { throw Error(where_ + ": " + what); }
  void skip() { while (i_ < t_.size() && std::isspace(static_cast<unsigned char>(t_[i_]))) ++i_; }
  char peek() { skip(); return i_ < t_.size() ? t_[i_] : '\0'; }
  void expect(char c) {
    if (peek() != c)
      fail(std::string("expected '") + c + "' at character " + std::to_string(i_) + " of " + quote(t_));
    ++i_;
  }
  std::string string_literal() {
    char q = peek();
    if (q != '\'' && q != '"') fail("expected a quoted string at character " + std::to_string(i_) + " of " + quote(t_));
    std::size_t e = t_.find(q, i_ + 1);
    if (e == std::string::npos) fail("unterminated string in " + quote(t_));
    std::string s = t_.substr(i_ + 1, e - i_ - 1);
    i_ = e + 1;
    return s;
  }
  PyValue parse_value() {
    PyValue v;
    char c = peek();
    if (c == '\'' || c == '"') {
      v.kind = PyValue::string;
      v.text = string_literal();
    } else if (t_.compare(i_, 4, "True") == 0) {
      v.kind = PyValue::boolean;
      v.flag = true;
      i_ += 4;
    } else if (t_.compare(i_, 5, "False") == 0) {
      v.kind = PyValue::boolean;
      i_ += 5;
    } else if (c == '(') {
      v.kind = PyValue::tuple;
      ++i_;
      while (true) {
        if (peek() == ')') { ++i_; break; }
        std::size_t b = i_;
        while (i_ < t_.size() && (std::isdigit(static_cast<unsigned char>(t_[i_])) || t_[i_] == '-' || t_[i_] == 'L')) ++i_;
        std::string num = t_.substr(b, i_ - b);
        if (!num.empty() && num.back() == 'L') num.pop_back();
        long long n = 0;
        if (!parse_int(num, n)) fail("expected an integer in the shape at character " + std::to_string(b) + " of " + quote(t_));
        v.items.push_back(n);
        if (peek() == ',') { ++i_; continue; }
        expect(')');
        break;
      }
    } else {
      fail("unsupported value at character " + std::to_string(i_) + " of " + quote(t_));
    }
    return v;
  }

  const std::string& t_;
  std::string where_;
  std::size_t i_ = 0;
};

// ---- images

SampleType oiio_sample_type(OIIO::TypeDesc t) {
  switch (t.basetype) {
    case OIIO::TypeDesc::UINT8: return SampleType::u8;
    case OIIO::TypeDesc::INT8: return SampleType::i8;
    case OIIO::TypeDesc::UINT16: return SampleType::u16;
    case OIIO::TypeDesc::INT16: return SampleType::i16;
    case OIIO::TypeDesc::UINT32: return SampleType::u32;
    case OIIO::TypeDesc::INT32: return SampleType::i32;
    case OIIO::TypeDesc::DOUBLE: return SampleType::f64;
    default: return SampleType::f32;
  }
}

/// TIFF readers trust the file's offsets, and a truncated multi-page TIFF just looks shorter:
/// walks the directory chain (classic and BigTIFF) checking that every directory, every
/// out-of-line tag value and every strip or tile lies within the file. Returns the number of
/// directories (pages), or 0 if the file is not a TIFF.
std::size_t check_tiff_structure(const std::string& path) {
  const std::uint64_t size = file_size(path);
  std::ifstream is;
  open_file(is, path);
  auto bytes_at = [&](std::uint64_t at, std::size_t n, unsigned char* out) {
    if (at > size || n > size - at) return false;
    is.clear();
    is.seekg(static_cast<std::streamoff>(at));
    is.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
    return static_cast<std::size_t>(is.gcount()) == n;
  };
  unsigned char h[16] = {0};
  if (!bytes_at(0, 8, h)) return 0;
  bool big;
  if (h[0] == 'I' && h[1] == 'I') big = false;
  else if (h[0] == 'M' && h[1] == 'M') big = true;
  else return 0;
  const unsigned magic = load<std::uint16_t>(h + 2, big);
  if (magic != 42 && magic != 43) return 0;
  const bool bigtiff = magic == 43;
  std::uint64_t next;
  if (bigtiff) {
    if (!bytes_at(0, 16, h)) throw Error(path + ": byte offset 8: BigTIFF header is truncated");
    next = load<std::uint64_t>(h + 8, big);
  } else {
    next = load<std::uint32_t>(h + 4, big);
  }
  auto fail = [&](std::uint64_t at, const std::string& what) {
    throw Error(path + ": byte offset " + std::to_string(at) + ": " + what + " (the TIFF file is truncated or corrupt)");
  };
  const std::size_t offset_size = bigtiff ? 8 : 4, entry_size = bigtiff ? 20 : 12;
  std::size_t pages = 0;
  std::vector<std::uint64_t> seen;
  while (next != 0) {
    if (std::find(seen.begin(), seen.end(), next) != seen.end() || seen.size() > 100000)
      fail(next, "the directory chain loops");
    seen.push_back(next);
    const std::uint64_t dir = next;
    unsigned char c[8];
    if (!bytes_at(dir, bigtiff ? 8 : 2, c)) fail(dir, "directory " + std::to_string(pages) + " lies past the end of the file");
    const std::uint64_t n = bigtiff ? load<std::uint64_t>(c, big) : load<std::uint16_t>(c, big);
    const std::uint64_t first = dir + (bigtiff ? 8 : 2);
    if (n > 100000 || first + n * entry_size + offset_size > size)
      fail(dir, "directory " + std::to_string(pages) + " runs past the end of the file");
    std::vector<unsigned char> entries(static_cast<std::size_t>(n * entry_size + offset_size));
    if (!bytes_at(first, entries.size(), entries.data())) fail(dir, "cannot read directory " + std::to_string(pages));
    std::vector<std::uint64_t> offsets[2], counts[2];  // strips, tiles
    for (std::uint64_t k = 0; k < n; ++k) {
      const unsigned char* e = entries.data() + k * entry_size;
      const unsigned tag = load<std::uint16_t>(e, big), type = load<std::uint16_t>(e + 2, big);
      const std::uint64_t count = bigtiff ? load<std::uint64_t>(e + 4, big) : load<std::uint32_t>(e + 4, big);
      static const unsigned sizes[19] = {0, 1, 1, 2, 4, 8, 1, 1, 2, 4, 8, 4, 8, 4, 0, 0, 8, 8, 8};
      const unsigned tsize = type < 19 ? sizes[type] : 0;
      if (tsize == 0) continue;  // unknown types are skipped by readers too
      if (count > size) fail(first + k * entry_size, "tag " + std::to_string(tag) + " has " + std::to_string(count) + " values");
      const std::uint64_t bytes = count * tsize;
      const unsigned char* inline_value = e + (bigtiff ? 12 : 8);
      std::vector<unsigned char> value;
      if (bytes <= offset_size) {
        value.assign(inline_value, inline_value + bytes);
      } else {
        const std::uint64_t at = bigtiff ? load<std::uint64_t>(inline_value, big) : load<std::uint32_t>(inline_value, big);
        if (at > size || bytes > size - at)
          fail(first + k * entry_size, "the values of tag " + std::to_string(tag) + " lie past the end of the file");
        if (tag == 273 || tag == 279 || tag == 324 || tag == 325) {
          value.resize(static_cast<std::size_t>(bytes));
          if (!bytes_at(at, value.size(), value.data())) fail(at, "cannot read tag " + std::to_string(tag));
        }
      }
      if (tag == 273 || tag == 279 || tag == 324 || tag == 325) {
        std::vector<std::uint64_t>& out = (tag == 273 || tag == 324 ? offsets : counts)[tag >= 324 ? 1 : 0];
        for (std::uint64_t i = 0; i < count; ++i) {
          const unsigned char* p = value.data() + i * tsize;
          out.push_back(tsize == 2 ? load<std::uint16_t>(p, big) : tsize == 4 ? load<std::uint32_t>(p, big) : load<std::uint64_t>(p, big));
        }
      }
    }
    for (int kind = 0; kind < 2; ++kind)
      for (std::size_t i = 0; i < offsets[kind].size() && i < counts[kind].size(); ++i)
        if (offsets[kind][i] > size || counts[kind][i] > size - offsets[kind][i])
          fail(offsets[kind][i], std::string(kind ? "tile " : "strip ") + std::to_string(i) + " of page " + std::to_string(pages) +
                                     " runs past the end of the file");
    const unsigned char* link = entries.data() + n * entry_size;
    next = bigtiff ? load<std::uint64_t>(link, big) : load<std::uint32_t>(link, big);
    ++pages;
  }
  if (pages == 0) fail(bigtiff ? 8 : 4, "no image directory");
  return pages;
}

std::string oiio_error(const std::string& text) {
  std::string t = clean(trim(text), 200);
  return t.empty() ? "unknown error" : t;
}

}  // namespace

const char* sample_type_name(SampleType type) {
  switch (type) {
    case SampleType::u8: return "u8";
    case SampleType::i8: return "i8";
    case SampleType::u16: return "u16";
    case SampleType::i16: return "i16";
    case SampleType::u32: return "u32";
    case SampleType::i32: return "i32";
    case SampleType::f32: return "f32";
    case SampleType::f64: return "f64";
  }
  return "?";
}

std::size_t sample_size(SampleType type) {
  switch (type) {
    case SampleType::u8:
    case SampleType::i8: return 1;
    case SampleType::u16:
    case SampleType::i16: return 2;
    case SampleType::u32:
    case SampleType::i32:
    case SampleType::f32: return 4;
    case SampleType::f64: return 8;
  }
  return 1;
}

SampleType parse_sample_type(const std::string& text) {
  static const std::map<std::string, SampleType> names = {
      {"u8", SampleType::u8},     {"uint8", SampleType::u8},     {"uchar", SampleType::u8},
      {"i8", SampleType::i8},     {"int8", SampleType::i8},
      {"u16", SampleType::u16},   {"uint16", SampleType::u16},   {"ushort", SampleType::u16},
      {"i16", SampleType::i16},   {"int16", SampleType::i16},    {"short", SampleType::i16},
      {"u32", SampleType::u32},   {"uint32", SampleType::u32},   {"uint", SampleType::u32},
      {"i32", SampleType::i32},   {"int32", SampleType::i32},    {"int", SampleType::i32},
      {"f32", SampleType::f32},   {"float32", SampleType::f32},  {"float", SampleType::f32},
      {"f64", SampleType::f64},   {"float64", SampleType::f64},  {"double", SampleType::f64}};
  auto it = names.find(lower(trim(text)));
  if (it == names.end())
    throw Error("--type: unknown sample type " + quote(text) + " (expected u8, i8, u16, i16, u32, i32, f32 or f64)");
  return it->second;
}

glm::ivec3 parse_dims(const std::string& text) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : text) {
    if (c == 'x' || c == 'X' || c == ',') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  const std::string where = "--dims " + quote(text);
  if (parts.size() != 3) throw Error(where + ": expected three sizes as WxHxD (e.g. 256x256x128)");
  glm::ivec3 d{0};
  for (int a = 0; a < 3; ++a) {
    long long n = 0;
    if (!parse_int(trim(parts[a]), n)) throw Error(where + ": " + quote(parts[a]) + " is not an integer");
    if (n < 1 || n > kMaxDim) throw Error(where + ": size " + std::to_string(n) + " is out of range (1.." + std::to_string(kMaxDim) + ")");
    d[a] = int(n);
  }
  voxel_count(d, where);
  return d;
}

DenseVolume read_raw(const std::string& path, const RawLayout& layout) {
  DenseVolume v;
  v.source = path;
  v.dims = layout.dims;
  v.source_type = layout.type;
  const std::uint64_t count = voxel_count(layout.dims, path + ": --dims " + dims_text(layout.dims));
  const std::uint64_t size = file_size(path);
  const std::uint64_t needed = count * sample_size(layout.type);
  if (layout.header_bytes > size || size - layout.header_bytes != needed) {
    std::string msg = path + ": file has " + std::to_string(size) + " bytes, --dims " + dims_text(layout.dims) +
                      " of " + sample_type_name(layout.type) + " needs " + std::to_string(needed);
    if (layout.header_bytes > 0) msg += " after a header of " + std::to_string(layout.header_bytes);
    throw Error(msg);
  }
  FileSource src(path, layout.header_bytes);
  read_samples(src, v, layout.big_endian, path);
  return v;
}

DenseVolume read_nrrd(const std::string& path) {
  const std::uint64_t size = file_size(path);
  std::ifstream is;
  open_file(is, path);

  // The header: lines up to a blank line (attached data follows) or the end of the file.
  constexpr std::uint64_t kMaxHeader = 1 << 20;
  std::vector<std::pair<int, std::string>> lines;
  std::uint64_t offset = 0;
  bool blank = false;
  {
    std::string line;
    int number = 0;
    char c;
    bool any = false;
    while (is.get(c)) {
      ++offset;
      any = true;
      if (offset > kMaxHeader)
        throw Error(path + ": line " + std::to_string(number + 1) + ": header longer than 1 MiB without a blank line");
      if (c == '\n') {
        ++number;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (number == 1) {
          bool ok = line.size() == 8 && line.compare(0, 7, "NRRD000") == 0 && line[7] >= '1' && line[7] <= '5';
          if (!ok) throw Error(path + ": line 1: not a NRRD file (expected NRRD0001..NRRD0005, got " + quote(line) + ")");
        }
        if (line.empty()) {
          blank = true;
          any = false;
          break;
        }
        lines.emplace_back(number, line);
        line.clear();
        any = false;
      } else {
        line += c;
        if (number == 0 && line.size() == 8 && line.compare(0, 4, "NRRD") != 0)
          throw Error(path + ": line 1: not a NRRD file (expected NRRD0001..NRRD0005, got " + quote(line) + ")");
      }
    }
    if (any) {  // a last line without newline
      ++number;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (number == 1) throw Error(path + ": line 1: not a NRRD file (no header lines)");
      lines.emplace_back(number, line);
    }
    if (number == 0) throw Error(path + ": line 1: not a NRRD file (empty)");
  }

  // Fields.
  std::map<std::string, NrrdField> fields;
  for (std::size_t k = 1; k < lines.size(); ++k) {
    const auto& [number, line] = lines[k];
    if (!line.empty() && line[0] == '#') continue;
    std::size_t kv = line.find(":=");
    std::size_t colon = line.find(": ");
    if (kv != std::string::npos && (colon == std::string::npos || kv < colon)) continue;  // key:=value
    if (colon == std::string::npos) {
      if (!line.empty() && line.back() == ':') colon = line.size() - 1;  // "field:" with an empty value
      else throw Error(path + ": line " + std::to_string(number) + ": expected 'field: value', got " + quote(line));
    }
    std::string name = lower(trim(line.substr(0, colon)));
    if (name == "datafile") name = "data file";
    if (name == "lineskip") name = "line skip";
    if (name == "byteskip") name = "byte skip";
    if (name == "spacedirections") name = "space directions";
    if (name == "spaceorigin") name = "space origin";
    if (name == "spacedimension") name = "space dimension";
    NrrdField f{number, trim(colon + 2 <= line.size() ? line.substr(colon + 2) : std::string())};
    auto [it, fresh] = fields.emplace(name, f);
    if (!fresh)
      throw Error(path + ": line " + std::to_string(number) + " (" + name + "): given twice (first on line " +
                  std::to_string(it->second.line) + ")");
  }
  auto where = [&](const std::string& name) {
    return path + ": line " + std::to_string(fields.at(name).line) + " (" + name + ")";
  };
  auto need = [&](const std::string& name) -> const std::string& {
    auto it = fields.find(name);
    if (it == fields.end()) throw Error(path + ": header: no '" + name + "' field");
    return it->second.value;
  };

  DenseVolume v;
  v.source = path;
  const std::string& type_text = need("type");
  v.source_type = nrrd_type(where("type"), type_text);
  long long dimension = 0;
  if (!parse_int(need("dimension"), dimension))
    throw Error(where("dimension") + ": expected an integer, got " + quote(fields["dimension"].value));
  if (dimension != 3)
    throw Error(where("dimension") + ": a volume needs dimension 3, got " + std::to_string(dimension));
  {
    std::vector<std::string> s = split_ws(need("sizes"));
    if (s.size() != 3)
      throw Error(where("sizes") + ": expected 3 sizes, got " + std::to_string(s.size()));
    for (int a = 0; a < 3; ++a) {
      long long n = 0;
      if (!parse_int(s[a], n)) throw Error(where("sizes") + ": " + quote(s[a]) + " is not an integer");
      if (n < 1 || n > kMaxDim)
        throw Error(where("sizes") + ": size " + std::to_string(n) + " is out of range (1.." + std::to_string(kMaxDim) + ")");
      v.dims[a] = int(n);
    }
    voxel_count(v.dims, where("sizes"));
  }
  const std::uint64_t count = voxel_count(v.dims, where("sizes"));
  const std::uint64_t needed = count * sample_size(v.source_type);

  std::string encoding = lower(need("encoding"));
  bool gzip = false;
  if (encoding == "gzip" || encoding == "gz") gzip = true;
  else if (encoding != "raw")
    throw Error(where("encoding") + ": unsupported encoding " + quote(encoding) + " (raw and gzip are supported)");

  bool big = false;
  if (fields.count("endian")) {
    std::string e = lower(fields["endian"].value);
    if (e == "big") big = true;
    else if (e != "little") throw Error(where("endian") + ": expected little or big, got " + quote(e));
  } else if (sample_size(v.source_type) > 1) {
    throw Error(path + ": header: no 'endian' field (needed for " + std::to_string(sample_size(v.source_type)) +
                "-byte samples)");
  }

  if (fields.count("space dimension")) {
    long long sd = 0;
    if (!parse_int(fields["space dimension"].value, sd) || sd != 3)
      throw Error(where("space dimension") + ": expected 3, got " + quote(fields["space dimension"].value));
  }
  glm::dvec3 direction_sign{1.0};
  if (fields.count("space directions")) {
    if (fields.count("spacings"))
      throw Error(where("spacings") + ": both 'spacings' and 'space directions' given");
    std::vector<std::string> dirs = split_vectors(fields["space directions"].value);
    if (dirs.size() != 3)
      throw Error(where("space directions") + ": expected 3 vectors, got " + std::to_string(dirs.size()));
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 d;
      if (!parse_vector(dirs[a], d) || !std::isfinite(d.x) || !std::isfinite(d.y) || !std::isfinite(d.z))
        throw Error(where("space directions") + ": axis " + std::to_string(a) + ": expected a vector (x,y,z) of numbers, got " +
                    quote(dirs[a]));
      double diag = d[a];
      double off = 0;
      for (int b = 0; b < 3; ++b)
        if (b != a) off = std::max(off, std::abs(d[b]));
      if (diag == 0 || off > 1e-9 * std::abs(diag))
        throw Error(where("space directions") + ": axis " + std::to_string(a) + " direction " + clean(dirs[a]) +
                    " is not along " + "xyz"[a] + " (rotated or permuted volumes are not supported)");
      v.spacing[a] = std::abs(diag);
      direction_sign[a] = diag < 0 ? -1.0 : 1.0;
    }
  } else if (fields.count("spacings")) {
    std::vector<std::string> s = split_ws(fields["spacings"].value);
    if (s.size() != 3) throw Error(where("spacings") + ": expected 3 spacings, got " + std::to_string(s.size()));
    for (int a = 0; a < 3; ++a) {
      double d = 0;
      if (!parse_double(s[a], d) || !std::isfinite(d) || d <= 0)
        throw Error(where("spacings") + ": spacing " + quote(s[a]) + " is not a positive number");
      v.spacing[a] = d;
    }
  }
  if (fields.count("space origin")) {
    glm::dvec3 o;
    if (!parse_vector(fields["space origin"].value, o) || !std::isfinite(o.x) || !std::isfinite(o.y) || !std::isfinite(o.z))
      throw Error(where("space origin") + ": expected (x,y,z) numbers, got " + quote(fields["space origin"].value));
    v.origin = o;
  }

  long long line_skip = 0, byte_skip = 0;
  if (fields.count("line skip") && (!parse_int(fields["line skip"].value, line_skip) || line_skip < 0))
    throw Error(where("line skip") + ": expected a non-negative integer, got " + quote(fields["line skip"].value));
  if (fields.count("byte skip") && (!parse_int(fields["byte skip"].value, byte_skip) || byte_skip < -1))
    throw Error(where("byte skip") + ": expected an integer >= -1, got " + quote(fields["byte skip"].value));
  if (gzip && (line_skip != 0 || byte_skip != 0))
    throw Error(where(line_skip ? "line skip" : "byte skip") + ": skips are not supported with gzip encoding");

  // Where the data is.
  std::string data_path = path, label = path;
  std::uint64_t data_offset = offset, data_size = size;
  if (fields.count("data file")) {
    std::string name = fields["data file"].value;
    if (name.empty() || name.find('%') != std::string::npos || name.rfind("LIST", 0) == 0 || split_ws(name).size() > 1)
      throw Error(where("data file") + ": " + quote(name) + ": only a single data file is supported (no LIST or %d patterns)");
    fs::path p(name);
    if (p.is_relative()) p = fs::path(path).parent_path() / p;
    data_path = p.string();
    label = where("data file") + ": " + data_path;
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) throw Error(label + ": no such file");
    data_size = fs::file_size(p, ec);
    if (ec) throw Error(label + ": cannot read (" + ec.message() + ")");
    data_offset = 0;
  } else if (!blank) {
    throw Error(path + ": header: no data (no blank line before attached data, and no 'data file' field)");
  }
  if (line_skip > 0) {
    std::ifstream ds;
    open_file(ds, data_path);
    ds.seekg(static_cast<std::streamoff>(data_offset));
    long long skipped = 0;
    char c;
    while (skipped < line_skip && ds.get(c)) {
      ++data_offset;
      if (c == '\n') ++skipped;
    }
    if (skipped < line_skip)
      throw Error(label + ": file ends after " + std::to_string(skipped) + " of the " + std::to_string(line_skip) +
                  " lines to skip");
  }
  if (byte_skip == -1) {
    if (data_size < needed)
      throw Error(label + ": file has " + std::to_string(data_size) + " bytes, sizes " + dims_text(v.dims) + " of " +
                  sample_type_name(v.source_type) + " need " + std::to_string(needed));
    data_offset = data_size - needed;
  } else {
    data_offset += std::uint64_t(byte_skip);
  }
  if (data_offset > data_size)
    throw Error(label + ": file has " + std::to_string(data_size) + " bytes, the data would start at byte offset " +
                std::to_string(data_offset));
  const std::uint64_t available = data_size - data_offset;
  if (gzip) {
    check_gzip_bound(label, available, needed);
    GzipSource src(data_path, data_offset, label);
    read_samples(src, v, big, label);
  } else {
    if (available < needed)
      throw Error(label + ": byte offset " + std::to_string(data_offset) + ": " + std::to_string(available) +
                  " bytes of data, sizes " + dims_text(v.dims) + " of " + sample_type_name(v.source_type) + " need " +
                  std::to_string(needed));
    FileSource src(data_path, data_offset);
    read_samples(src, v, big, label);
  }
  for (int a = 0; a < 3; ++a)
    if (direction_sign[a] < 0) {
      flip_axis(v, a);
      v.origin[a] -= double(v.dims[a] - 1) * v.spacing[a];
    }
  return v;
}

DenseVolume read_inr(const std::string& path) {
  const std::uint64_t size = file_size(path);
  const bool gzip = is_gzip_file(path);
  std::unique_ptr<ByteSource> src;
  if (gzip) src = std::make_unique<GzipSource>(path, 0, path);
  else src = std::make_unique<FileSource>(path, 0);

  // The header: 256-byte blocks up to the one holding "##}".
  std::string header;
  const std::string magic = "#INRIMAGE-4#{";
  while (true) {
    char block[256];
    std::size_t got = src->read(reinterpret_cast<unsigned char*>(block), 256);
    header.append(block, got);
    if (header.size() >= magic.size() && header.compare(0, magic.size(), magic) != 0)
      throw Error(path + ": header line 1: not an INR file (expected " + magic + ", got " + quote(header.substr(0, magic.size())) + ")");
    if (got < 256)
      throw Error(path + ": header: file ends at byte offset " + std::to_string(header.size()) +
                  " inside the header (a header is a multiple of 256 bytes ending with ##})");
    if (header.find("##}") != std::string::npos) break;
    if (header.size() >= 64 * 256) throw Error(path + ": header: no ##} in the first 16384 bytes");
  }
  std::map<std::string, std::pair<int, std::string>> fields;
  {
    std::size_t b = 0;
    int number = 0;
    bool closed = false;
    while (b < header.size() && !closed) {
      std::size_t e = header.find('\n', b);
      if (e == std::string::npos) e = header.size();
      std::string line = header.substr(b, e - b);
      b = e + 1;
      ++number;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (number == 1) continue;  // the magic
      if (line.rfind("##}", 0) == 0) { closed = true; break; }
      if (line.empty() || line[0] == '#') continue;
      std::size_t eq = line.find('=');
      if (eq == std::string::npos)
        throw Error(path + ": header line " + std::to_string(number) + ": expected KEY=VALUE, got " + quote(line));
      std::string key = trim(line.substr(0, eq));
      auto [it, fresh] = fields.emplace(key, std::make_pair(number, trim(line.substr(eq + 1))));
      if (!fresh)
        throw Error(path + ": header line " + std::to_string(number) + " (" + clean(key) + "): given twice (first on line " +
                    std::to_string(it->second.first) + ")");
    }
    if (!closed) throw Error(path + ": header: ##} must start a line");
  }
  auto where = [&](const std::string& key) {
    return path + ": header line " + std::to_string(fields.at(key).first) + " (" + key + ")";
  };
  auto need = [&](const std::string& key) -> const std::string& {
    auto it = fields.find(key);
    if (it == fields.end()) throw Error(path + ": header: no " + key + " field");
    return it->second.second;
  };
  auto integer = [&](const std::string& key, long long lo, long long hi) {
    long long n = 0;
    if (!parse_int(need(key), n)) throw Error(where(key) + ": expected an integer, got " + quote(need(key)));
    if (n < lo || n > hi)
      throw Error(where(key) + ": " + std::to_string(n) + " is out of range (" + std::to_string(lo) + ".." + std::to_string(hi) + ")");
    return n;
  };

  DenseVolume v;
  v.source = path;
  v.dims = glm::ivec3(int(integer("XDIM", 1, kMaxDim)), int(integer("YDIM", 1, kMaxDim)), int(integer("ZDIM", 1, kMaxDim)));
  const std::uint64_t count = voxel_count(v.dims, path + ": header (XDIM, YDIM, ZDIM)");
  if (fields.count("VDIM") && integer("VDIM", 1, 1 << 20) != 1)
    throw Error(where("VDIM") + ": only scalar images (VDIM=1) are supported, got " + need("VDIM"));
  std::string type = lower(need("TYPE"));
  std::string pix = lower(need("PIXSIZE"));
  long long bits = 0;
  {
    std::vector<std::string> p = split_ws(pix);
    if (p.size() != 2 || p[1] != "bits" || !parse_int(p[0], bits))
      throw Error(where("PIXSIZE") + ": expected 'N bits', got " + quote(pix));
  }
  if (type == "unsigned fixed" || type == "signed fixed") {
    bool sign = type[0] == 's';
    if (bits == 8) v.source_type = sign ? SampleType::i8 : SampleType::u8;
    else if (bits == 16) v.source_type = sign ? SampleType::i16 : SampleType::u16;
    else if (bits == 32) v.source_type = sign ? SampleType::i32 : SampleType::u32;
    else throw Error(where("PIXSIZE") + ": " + std::to_string(bits) + " bits is not supported for " + type + " (8, 16, 32)");
  } else if (type == "float") {
    if (bits == 32) v.source_type = SampleType::f32;
    else if (bits == 64) v.source_type = SampleType::f64;
    else throw Error(where("PIXSIZE") + ": " + std::to_string(bits) + " bits is not supported for float (32, 64)");
  } else {
    throw Error(where("TYPE") + ": unsupported type " + quote(type) + " (unsigned fixed, signed fixed, float)");
  }
  if (fields.count("SCALE")) {
    std::string s = trim(need("SCALE"));
    if (s != "2**0") throw Error(where("SCALE") + ": only SCALE=2**0 is supported, got " + quote(s));
  }
  bool big = false;
  if (fields.count("CPU")) {
    std::string cpu = lower(need("CPU"));
    if (cpu == "sun" || cpu == "sgi") big = true;
    else if (cpu != "decm" && cpu != "alpha" && cpu != "pc")
      throw Error(where("CPU") + ": unknown CPU " + quote(cpu) + " (decm, alpha, pc, sun, sgi)");
  } else if (sample_size(v.source_type) > 1) {
    throw Error(path + ": header: no CPU field (the byte order of " + std::to_string(bits) + "-bit samples)");
  }
  const char* spacing_keys[3] = {"VX", "VY", "VZ"};
  const char* origin_keys[3] = {"TX", "TY", "TZ"};
  for (int a = 0; a < 3; ++a) {
    if (fields.count(spacing_keys[a])) {
      double d = 0;
      if (!parse_double(need(spacing_keys[a]), d) || !std::isfinite(d) || d <= 0)
        throw Error(where(spacing_keys[a]) + ": expected a positive number, got " + quote(need(spacing_keys[a])));
      v.spacing[a] = d;
    }
    if (fields.count(origin_keys[a])) {
      double d = 0;
      if (!parse_double(need(origin_keys[a]), d) || !std::isfinite(d))
        throw Error(where(origin_keys[a]) + ": expected a number, got " + quote(need(origin_keys[a])));
      v.origin[a] = d;
    }
  }
  const std::uint64_t needed = count * sample_size(v.source_type);
  if (gzip) {
    check_gzip_bound(path, size, needed + header.size());
  } else if (size - header.size() != needed) {
    throw Error(path + ": byte offset " + std::to_string(header.size()) + ": file has " + std::to_string(size - header.size()) +
                " bytes of data, " + dims_text(v.dims) + " of " + sample_type_name(v.source_type) + " needs " +
                std::to_string(needed));
  }
  read_samples(*src, v, big, path);
  return v;
}

DenseVolume read_npy(const std::string& path) {
  const std::uint64_t size = file_size(path);
  std::ifstream is;
  open_file(is, path);
  unsigned char pre[12] = {0};
  is.read(reinterpret_cast<char*>(pre), 8);
  if (is.gcount() < 8 || std::memcmp(pre, "\x93NUMPY", 6) != 0)
    throw Error(path + ": byte offset 0: not a .npy file (no \\x93NUMPY magic)");
  const int major = pre[6];
  if (major < 1 || major > 3)
    throw Error(path + ": byte offset 6: unsupported .npy version " + std::to_string(major) + "." + std::to_string(pre[7]));
  std::uint64_t header_len = 0, preamble = 0;
  if (major == 1) {
    is.read(reinterpret_cast<char*>(pre + 8), 2);
    if (is.gcount() < 2) throw Error(path + ": byte offset 8: file ends inside the header length");
    header_len = load<std::uint16_t>(pre + 8, false);
    preamble = 10;
  } else {
    is.read(reinterpret_cast<char*>(pre + 8), 4);
    if (is.gcount() < 4) throw Error(path + ": byte offset 8: file ends inside the header length");
    header_len = load<std::uint32_t>(pre + 8, false);
    preamble = 12;
  }
  if (header_len > (1u << 24) || preamble + header_len > size)
    throw Error(path + ": header: length " + std::to_string(header_len) + " runs past the end of the file (" +
                std::to_string(size) + " bytes)");
  std::string header(static_cast<std::size_t>(header_len), '\0');
  is.read(header.data(), static_cast<std::streamsize>(header_len));
  if (static_cast<std::uint64_t>(is.gcount()) != header_len) throw Error(path + ": header: cannot read");
  const std::string where = path + ": header";
  std::map<std::string, PyValue> dict = PyDictParser(header, where).parse();
  auto need = [&](const std::string& key, PyValue::Kind kind) -> const PyValue& {
    auto it = dict.find(key);
    if (it == dict.end()) throw Error(where + ": no '" + key + "' key");
    if (it->second.kind != kind) throw Error(where + ": '" + key + "' has the wrong kind of value");
    return it->second;
  };
  const std::string descr = need("descr", PyValue::string).text;
  const bool fortran = need("fortran_order", PyValue::boolean).flag;
  const std::vector<long long>& shape = need("shape", PyValue::tuple).items;

  DenseVolume v;
  v.source = path;
  static const std::map<std::string, SampleType> kinds = {
      {"u1", SampleType::u8},  {"i1", SampleType::i8},  {"u2", SampleType::u16}, {"i2", SampleType::i16},
      {"u4", SampleType::u32}, {"i4", SampleType::i32}, {"f4", SampleType::f32}, {"f8", SampleType::f64}};
  bool big = false;
  {
    auto bad = [&] { return Error(where + ": unsupported dtype " + quote(descr) + " (u1, i1, u2, i2, u4, i4, f4, f8)"); };
    if (descr.size() != 3) throw bad();
    char order = descr[0];
    if (order == '>') big = true;
    else if (order != '<' && order != '|' && order != '=') throw bad();
    auto it = kinds.find(descr.substr(1));
    if (it == kinds.end()) throw bad();
    v.source_type = it->second;
  }
  if (shape.size() != 3)
    throw Error(where + ": shape has " + std::to_string(shape.size()) + " dimensions, a volume needs 3");
  for (long long s : shape)
    if (s < 1 || s > kMaxDim)
      throw Error(where + ": shape size " + std::to_string(s) + " is out of range (1.." + std::to_string(kMaxDim) + ")");
  if (fortran) v.dims = glm::ivec3(int(shape[0]), int(shape[1]), int(shape[2]));
  else v.dims = glm::ivec3(int(shape[2]), int(shape[1]), int(shape[0]));
  const std::uint64_t count = voxel_count(v.dims, where + " (shape)");
  const std::uint64_t needed = count * sample_size(v.source_type);
  const std::uint64_t offset = preamble + header_len;
  if (size - offset != needed)
    throw Error(path + ": byte offset " + std::to_string(offset) + ": file has " + std::to_string(size - offset) +
                " bytes of data, shape " + dims_text(v.dims) + " of " + descr + " needs " + std::to_string(needed));
  FileSource src(path, offset);
  read_samples(src, v, big, path);
  return v;
}

DenseVolume read_image_stack(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("image stack: no image files given");
  struct Slice {
    std::string path;
    int subimage;
  };
  std::vector<Slice> slices;
  DenseVolume v;
  v.source = paths.front();
  int width = 0, height = 0;
  std::uint64_t total_bytes = 0;
  bool first = true;
  for (const std::string& path : paths) {
    total_bytes += file_size(path);
    const std::size_t tiff_pages = check_tiff_structure(path);
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw Error(path + ": cannot read as an image (" + oiio_error(OIIO::geterror()) + ")");
    int n = 0;
    while (true) {
      if (n > 0 && (paths.size() > 1 || !in->seek_subimage(n, 0))) break;
      const OIIO::ImageSpec& spec = in->spec();
      const std::string where = path + (n > 0 || paths.size() == 1 ? ": subimage " + std::to_string(n) : std::string());
      if (spec.depth != 1)
        throw Error(where + ": a volume image (depth " + std::to_string(spec.depth) + ") is not supported, only 2-D slices");
      if (spec.width < 1 || spec.height < 1 || spec.nchannels < 1)
        throw Error(where + ": empty image (" + std::to_string(spec.width) + "x" + std::to_string(spec.height) + ")");
      if (first) {
        width = spec.width;
        height = spec.height;
        v.source_type = oiio_sample_type(spec.format);
        first = false;
      } else if (spec.width != width || spec.height != height) {
        throw Error(where + ": slice is " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                    ", the first is " + std::to_string(width) + "x" + std::to_string(height));
      }
      slices.push_back({path, n});
      ++n;
      if (slices.size() > std::size_t(kMaxDim)) throw Error(path + ": too many subimages");
    }
    (void)in->geterror();  // seeking past the last subimage leaves an error message
    if (paths.size() == 1 && tiff_pages > std::size_t(n))
      throw Error(path + ": only " + std::to_string(n) + " of the file's " + std::to_string(tiff_pages) +
                  " TIFF pages can be read (the file is truncated or corrupt)");
    in->close();
  }
  v.dims = glm::ivec3(width, height, int(slices.size()));
  const std::uint64_t count = voxel_count(v.dims, paths.front() + ": image size");
  if (count > std::max<std::uint64_t>(total_bytes, 1) * 32768)
    throw Error(paths.front() + ": " + dims_text(v.dims) + " pixels from " + std::to_string(total_bytes) +
                " bytes of files: corrupt image size");
  v.source_bytes = count * sample_size(v.source_type);
  try {
    v.values.resize(count);
  } catch (const std::bad_alloc&) {
    throw Error(paths.front() + ": out of memory for " + std::to_string(count) + " voxels");
  }
  const std::size_t slice = std::size_t(width) * std::size_t(height);
  std::unique_ptr<OIIO::ImageInput> in;
  std::string open_path;
  for (std::size_t z = 0; z < slices.size(); ++z) {
    const Slice& s = slices[z];
    if (!in || open_path != s.path) {
      if (in) in->close();
      in = OIIO::ImageInput::open(s.path);
      open_path = s.path;
      if (!in) throw Error(s.path + ": cannot read as an image (" + oiio_error(OIIO::geterror()) + ")");
    }
    const std::string where = s.path + (paths.size() == 1 ? ": subimage " + std::to_string(s.subimage) : std::string());
    if (!in->read_image(s.subimage, 0, 0, 1, OIIO::TypeDesc::FLOAT, v.values.data() + z * slice))
      throw Error(where + ": cannot read pixels (" + oiio_error(in->geterror()) + ")");
  }
  return v;
}

DenseVolume read_dense_volume(const std::string& path, const std::optional<RawLayout>& raw) {
  if (raw) return read_raw(path, *raw);
  std::string name = lower(fs::path(path).filename().string());
  auto ends = [&](const std::string& s) { return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0; };
  if (ends(".raw") || ends(".bin") || ends(".dat"))
    throw Error(path + ": a raw volume needs --dims WxHxD and --type (u8, i8, u16, i16, u32, i32, f32, f64)");
  if (ends(".nrrd") || ends(".nhdr")) return read_nrrd(path);
  if (ends(".inr") || ends(".inr.gz")) return read_inr(path);
  if (ends(".npy")) return read_npy(path);
  std::string ext = lower(fs::path(path).extension().string());
  if (!ext.empty()) {
    // OpenImageIO's "format:ext,ext;format:ext" list.
    std::string list = OIIO::get_string_attribute("extension_list");
    std::string e = ext.substr(1);
    std::size_t i = 0;
    while (i < list.size()) {
      std::size_t colon = list.find(':', i);
      if (colon == std::string::npos) break;
      std::size_t semi = list.find(';', colon);
      if (semi == std::string::npos) semi = list.size();
      std::string exts(1, ',');
      exts += lower(list.substr(colon + 1, semi - colon - 1));
      exts += ',';
      std::string key(1, ',');
      key += e;
      key += ',';
      if (exts.find(key) != std::string::npos) return read_image_stack({path});
      i = semi + 1;
    }
  }
  file_size(path);  // a missing file says so first
  throw Error(path + ": unknown volume format " + quote(ext.empty() ? name : ext) +
              " (expected .nrrd, .nhdr, .inr, .inr.gz, .npy, an image such as .tif or .png, or a raw file with --dims and --type)");
}

std::optional<std::size_t> find_non_finite(const DenseVolume& volume) {
  for (std::size_t i = 0; i < volume.values.size(); ++i)
    if (!std::isfinite(volume.values[i])) return i;
  return std::nullopt;
}

}  // namespace barcast
