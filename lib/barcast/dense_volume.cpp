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

#include "dense_volume_internal.h"
#include "file_name.h"
#include "error.h"

namespace barcast {
namespace {

namespace fs = std::filesystem;

}  // namespace

namespace dense_detail {

std::string clean(const std::string& text, std::size_t limit) {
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

FileSource::FileSource(const std::string& path, std::uint64_t offset) {
  open_file(is_, path);
  is_.seekg(static_cast<std::streamoff>(offset));
  if (!is_) throw Error(path + ": cannot seek to byte offset " + std::to_string(offset));
}

std::size_t FileSource::read(unsigned char* dst, std::size_t n) {
  is_.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(n));
  return static_cast<std::size_t>(is_.gcount());
}

namespace {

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

}  // namespace

std::unique_ptr<ByteSource> open_gzip_source(const std::string& path, std::uint64_t offset, std::string label) {
  return std::make_unique<GzipSource>(path, offset, std::move(label));
}

void check_gzip_bound(const std::string& label, std::uint64_t compressed, std::uint64_t needed) {
  const std::uint64_t most = compressed * 1032 + 4096;
  if (needed > most)
    throw Error(label + ": gzip data of " + std::to_string(compressed) + " bytes cannot hold the " +
                std::to_string(needed) + " bytes the header needs");
}

// ---- decoding samples

namespace {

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

}  // namespace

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

}  // namespace dense_detail

using namespace dense_detail;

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

DenseVolume read_dense_volume(const std::string& path, const std::optional<RawLayout>& raw) {
  if (raw) return read_raw(path, *raw);
  std::string name = lower(fs::path(path).filename().string());
  auto ends = [&](const std::string& s) { return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0; };
  if (ends(".raw") || ends(".bin") || ends(".dat"))
    throw Error(path + ": a raw volume needs --dims WxHxD and --type (u8, i8, u16, i16, u32, i32, f32, f64)");
  if (ends(".nrrd") || ends(".nhdr")) return read_nrrd(path);
  if (ends(".inr") || ends(".inr.gz")) return read_inr(path);
  if (ends(".npy")) return read_npy(path);
  const std::string ext = lower_extension(path);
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
