#include "dense_volume.h"

#include <cctype>
#include <cstring>
#include <fstream>
#include <map>
#include <utility>

#include "dense_volume_internal.h"
#include "error.h"

namespace barcast {
using namespace dense_detail;
namespace {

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

}  // namespace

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

}  // namespace barcast
