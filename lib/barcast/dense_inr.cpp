#include "dense_volume.h"

#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <utility>

#include "dense_volume_internal.h"
#include "error.h"

namespace barcast {
using namespace dense_detail;
namespace {

// ---- INR

bool is_gzip_file(const std::string& path, std::uint64_t offset = 0) {
  std::ifstream is;
  open_file(is, path);
  is.seekg(static_cast<std::streamoff>(offset));
  unsigned char m[2] = {0, 0};
  is.read(reinterpret_cast<char*>(m), 2);
  return is.gcount() == 2 && m[0] == 0x1f && m[1] == 0x8b;
}

}  // namespace

DenseVolume read_inr(const std::string& path) {
  const std::uint64_t size = file_size(path);
  const bool gzip = is_gzip_file(path);
  std::unique_ptr<ByteSource> src;
  if (gzip) src = open_gzip_source(path, 0, path);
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

}  // namespace barcast
