#include "dense_volume.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <utility>

#include "dense_volume_internal.h"
#include "error.h"

namespace barcast {
using namespace dense_detail;
namespace {

namespace fs = std::filesystem;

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

}  // namespace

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
    std::unique_ptr<ByteSource> src = open_gzip_source(data_path, data_offset, label);
    read_samples(*src, v, big, label);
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

}  // namespace barcast
