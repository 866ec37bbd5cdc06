// Dense volume readers (raw, NRRD, INR, .npy, image stacks) and their conversion to fog and
// level-set grids: exact round trips from known data, errors that name the file and the place,
// and truncated or garbage files that must fail cleanly.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <openvdb/tools/Interpolation.h>
#include <zlib.h>
#include <unistd.h>

#include <glm/common.hpp>

#include "barcast/dense_to_grid.h"
#include "barcast/dense_volume.h"
#include "barcast/error.h"

namespace fs = std::filesystem;
using barcast::DenseVolume;
using barcast::SampleType;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    static int n = 0;
    path = fs::temp_directory_path() / ("barcast_dense_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream os(path, std::ios::binary);
  os.write(bytes.data(), std::streamsize(bytes.size()));
  ASSERT_TRUE(os.good()) << path;
}

std::string read_file(const std::string& path) {
  std::ifstream is(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(is), {});
}

/// An analytic ball: max(0, 1 - r/R), r the distance in voxels from the box's centre.
DenseVolume ball(glm::ivec3 dims = glm::ivec3(24), double radius = 10) {
  DenseVolume v;
  v.dims = dims;
  v.values.resize(std::size_t(dims.x) * dims.y * dims.z);
  const glm::dvec3 c = (glm::dvec3(dims) - 1.0) * 0.5;
  for (int z = 0; z < dims.z; ++z)
    for (int y = 0; y < dims.y; ++y)
      for (int x = 0; x < dims.x; ++x) {
        double r = std::sqrt((x - c.x) * (x - c.x) + (y - c.y) * (y - c.y) + (z - c.z) * (z - c.z));
        v.values[x + dims.x * (y + dims.y * z)] = float(std::max(0.0, 1.0 - r / radius));
      }
  v.source_type = SampleType::f32;
  return v;
}

/// The samples as `type` in the given byte order (values must be representable).
std::string encode(const std::vector<double>& values, SampleType type, bool big) {
  std::string out;
  const std::size_t size = barcast::sample_size(type);
  for (double d : values) {
    unsigned char b[8] = {0};
    std::uint64_t u = 0;
    switch (type) {
      case SampleType::u8: u = std::uint8_t(d); break;
      case SampleType::i8: u = std::uint8_t(std::int8_t(d)); break;
      case SampleType::u16: u = std::uint16_t(d); break;
      case SampleType::i16: u = std::uint16_t(std::int16_t(d)); break;
      case SampleType::u32: u = std::uint32_t(d); break;
      case SampleType::i32: u = std::uint32_t(std::int32_t(d)); break;
      case SampleType::f32: { float f = float(d); std::uint32_t w; std::memcpy(&w, &f, 4); u = w; break; }
      case SampleType::f64: std::memcpy(&u, &d, 8); break;
    }
    for (std::size_t k = 0; k < size; ++k) b[big ? size - 1 - k : k] = (unsigned char)(u >> (8 * k));
    out.append(reinterpret_cast<char*>(b), size);
  }
  return out;
}

std::vector<double> as_doubles(const std::vector<float>& v) { return std::vector<double>(v.begin(), v.end()); }

/// Values of the ball scaled to integers in 0..scale.
std::vector<double> ball_ints(double scale) {
  std::vector<double> out;
  for (float f : ball().values) out.push_back(std::round(f * scale));
  return out;
}

std::string gzip(const std::string& data) {
  z_stream zs;
  std::memset(&zs, 0, sizeof zs);
  EXPECT_EQ(deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
  std::string out(deflateBound(&zs, uLong(data.size())) + 64, '\0');
  zs.next_in = (Bytef*)data.data();
  zs.avail_in = uInt(data.size());
  zs.next_out = (Bytef*)out.data();
  zs.avail_out = uInt(out.size());
  EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

std::string nrrd_header(const std::string& type, const std::string& endian, const std::string& encoding,
                        const std::string& extra = "") {
  return "NRRD0004\n# made by test_dense_volume\ntype: " + type + "\ndimension: 3\nsizes: 24 24 24\nendian: " + endian +
         "\nencoding: " + encoding + "\n" + extra;
}

std::string inr_header(const std::string& type, int bits, const std::string& cpu, const std::string& extra = "") {
  std::string h = "#INRIMAGE-4#{\nXDIM=24\nYDIM=24\nZDIM=24\nVDIM=1\nTYPE=" + type + "\nPIXSIZE=" + std::to_string(bits) +
                  " bits\nSCALE=2**0\nCPU=" + cpu + "\n" + extra;
  const std::string end = "##}\n";
  std::size_t total = ((h.size() + end.size() + 255) / 256) * 256;
  h += std::string(total - h.size() - end.size(), '\n') + end;
  return h;
}

std::string npy(const std::string& descr, bool fortran, const std::string& shape, const std::string& data, int major = 1) {
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") + ", 'shape': " + shape + ", }";
  const std::size_t pre = major == 1 ? 10 : 12;
  std::size_t total = ((pre + dict.size() + 1 + 63) / 64) * 64;
  dict += std::string(total - pre - dict.size() - 1, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += char(major);
  out += char(0);
  std::size_t len = dict.size();
  out += char(len & 0xff);
  out += char((len >> 8) & 0xff);
  if (major != 1) out += std::string(2, '\0');
  return out + dict + data;
}

void expect_same(const DenseVolume& v, const std::vector<double>& expected, double tol = 0) {
  ASSERT_EQ(v.dims, glm::ivec3(24));
  ASSERT_EQ(v.values.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i)
    if (std::abs(v.values[i] - expected[i]) > tol) {
      ADD_FAILURE() << "value " << i << ": " << v.values[i] << " != " << expected[i];
      return;
    }
}

/// `f` throws barcast::Error whose message contains `text`.
template <class F>
void expect_error(F f, const std::string& text) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one containing '" << text << "'";
  } catch (const barcast::Error& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what() << "\n  should contain: " << text;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a barcast::Error: " << e.what();
  }
}

/// `f` succeeds or throws a barcast::Error naming `name`; anything else fails.
template <class F>
void expect_ok_or_error(F f, const std::string& name) {
  try {
    f();
  } catch (const barcast::Error& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a barcast::Error: " << e.what();
  }
}

// ---- readers

TEST(DenseRead, RawBigEndianU16WithHeader) {
  TempDir dir;
  const std::string path = dir / "ct.raw";
  const auto expected = ball_ints(60000);
  write_file(path, std::string(16, 'H') + encode(expected, SampleType::u16, true));
  barcast::RawLayout layout{glm::ivec3(24), SampleType::u16, true, 16};
  DenseVolume v = barcast::read_raw(path, layout);
  expect_same(v, expected);
  EXPECT_EQ(v.source_type, SampleType::u16);
  EXPECT_EQ(v.source_bytes, 24u * 24 * 24 * 2);
  // Read little endian, the same bytes give other values.
  layout.big_endian = false;
  EXPECT_NE(barcast::read_raw(path, layout).values, v.values);
}

TEST(DenseRead, RawEveryTypeAndByteOrder) {
  TempDir dir;
  const std::vector<double> ints = {0, 1, 2, 100, 127, 3, 4, 5};
  const std::vector<double> signed_ints = {-128, -1, 0, 1, 127, -5, 6, -7};
  const std::vector<double> reals = {0.5, -1.25, 3e10, -2e-3, 1, 0, 7.75, -0.0};
  for (SampleType t : {SampleType::u8, SampleType::i8, SampleType::u16, SampleType::i16, SampleType::u32, SampleType::i32,
                       SampleType::f32, SampleType::f64})
    for (bool big : {false, true}) {
      const bool is_signed = t == SampleType::i8 || t == SampleType::i16 || t == SampleType::i32;
      const bool is_real = t == SampleType::f32 || t == SampleType::f64;
      std::vector<double> values = is_real ? reals : is_signed ? signed_ints : ints;
      if (t == SampleType::u16) values[3] = 65535;
      if (t == SampleType::i16) values[0] = -32768;
      if (t == SampleType::u32) values[3] = 4000000000.0;
      if (t == SampleType::i32) values[0] = -2000000000.0;
      const std::string path = dir / (std::string("v_") + barcast::sample_type_name(t) + (big ? "be" : "le") + ".bin");
      write_file(path, encode(values, t, big));
      DenseVolume v = barcast::read_raw(path, {glm::ivec3(2, 2, 2), t, big, 0});
      ASSERT_EQ(v.values.size(), 8u);
      for (int i = 0; i < 8; ++i) EXPECT_EQ(v.values[i], float(values[i])) << barcast::sample_type_name(t) << " big " << big << " #" << i;
    }
}

TEST(DenseRead, RawSizeMismatchSaysWhatItNeeds) {
  TempDir dir;
  const std::string path = dir / "ct.raw";
  write_file(path, std::string(1000, '\0'));
  try {
    barcast::read_raw(path, {glm::ivec3(10), SampleType::u16, false, 0});
    FAIL() << "no error";
  } catch (const barcast::Error& e) {
    EXPECT_EQ(std::string(e.what()), path + ": file has 1000 bytes, --dims 10x10x10 of u16 needs 2000");
  }
  expect_error([&] { barcast::read_raw(path, {glm::ivec3(10), SampleType::u8, false, 1}); }, "after a header of 1");
  expect_error([&] { barcast::read_raw(dir / "missing.raw", {glm::ivec3(10), SampleType::u8, false, 0}); }, "missing.raw: no such file");
  expect_error([&] { barcast::read_dense_volume(path, std::nullopt); }, path + ": a raw volume needs --dims");
}

TEST(DenseRead, ParseTypeAndDims) {
  EXPECT_EQ(barcast::parse_sample_type("u8"), SampleType::u8);
  EXPECT_EQ(barcast::parse_sample_type("UINT16"), SampleType::u16);
  EXPECT_EQ(barcast::parse_sample_type("float"), SampleType::f32);
  EXPECT_EQ(barcast::parse_sample_type("double"), SampleType::f64);
  EXPECT_EQ(barcast::parse_sample_type("short"), SampleType::i16);
  expect_error([] { barcast::parse_sample_type("c8"); }, "--type: unknown sample type 'c8'");
  EXPECT_EQ(barcast::parse_dims("256x256x128"), glm::ivec3(256, 256, 128));
  expect_error([] { barcast::parse_dims("256x256"); }, "expected three sizes");
  expect_error([] { barcast::parse_dims("0x1x1"); }, "out of range");
  expect_error([] { barcast::parse_dims("ax1x1"); }, "is not an integer");
  expect_error([] { barcast::parse_dims("1073741824x1073741824x1073741824"); }, "more voxels");
}

TEST(DenseRead, NrrdRawAttached) {
  TempDir dir;
  const std::string path = dir / "vol.nrrd";
  const DenseVolume b = ball();
  write_file(path, nrrd_header("float", "little", "raw",
                               "space dimension: 3\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,2)\nspace origin: (-3, 1.5, 2)\n"
                               "kinds: domain domain domain\nmy key:=my value\n\n") +
                       encode(as_doubles(b.values), SampleType::f32, false));
  DenseVolume v = barcast::read_nrrd(path);
  expect_same(v, as_doubles(b.values));
  EXPECT_EQ(v.spacing, glm::dvec3(0.5, 0.5, 2));
  EXPECT_EQ(v.origin, glm::dvec3(-3, 1.5, 2));
  EXPECT_EQ(v.source_type, SampleType::f32);
  // The dispatcher, and CRLF line endings with spacings.
  std::string crlf = "NRRD0005\r\ntype: unsigned char\r\ndimension: 3\r\nsizes: 24 24 24\r\nencoding: raw\r\nspacings: 1 2 3\r\n\r\n";
  write_file(dir / "crlf.nrrd", crlf + encode(ball_ints(250), SampleType::u8, false));
  DenseVolume c = barcast::read_dense_volume(dir / "crlf.nrrd", std::nullopt);
  expect_same(c, ball_ints(250));
  EXPECT_EQ(c.spacing, glm::dvec3(1, 2, 3));
}

TEST(DenseRead, NrrdGzipAttached) {
  TempDir dir;
  const std::string path = dir / "vol.nrrd";
  const auto expected = ball_ints(30000);
  write_file(path, nrrd_header("short", "big", "gzip", "spacings: 0.25 0.25 0.25\n\n") +
                       gzip(encode(expected, SampleType::i16, true)));
  DenseVolume v = barcast::read_nrrd(path);
  expect_same(v, expected);
  EXPECT_EQ(v.spacing, glm::dvec3(0.25));
  EXPECT_EQ(v.source_type, SampleType::i16);
  // A corrupt stream names the file and the byte offset.
  std::string bytes = read_file(path);
  const std::size_t header = bytes.find("\n\n") + 2;
  for (std::size_t i = header + 20; i < header + 60; ++i) bytes[i] = char(0xA5 ^ bytes[i]);
  write_file(path, bytes);
  expect_error([&] { barcast::read_nrrd(path); }, path + ": ");
}

TEST(DenseRead, NrrdDetachedRawAndGzip) {
  TempDir dir;
  const auto expected = ball_ints(200);
  write_file(dir / "data.raw", std::string(7, 'x') + encode(expected, SampleType::u16, false));
  write_file(dir / "vol.nhdr", nrrd_header("uint16", "little", "raw", "byte skip: 7\ndata file: data.raw\n"));
  expect_same(barcast::read_nrrd(dir / "vol.nhdr"), expected);
  // byte skip -1: the data ends the file.
  write_file(dir / "tail.nhdr", nrrd_header("uint16", "little", "raw", "byteskip: -1\ndatafile: ./data.raw\n"));
  expect_same(barcast::read_nrrd(dir / "tail.nhdr"), expected);
  // line skip.
  write_file(dir / "lines.raw", "one\ntwo\n" + encode(expected, SampleType::u8, false));
  write_file(dir / "lines.nhdr", nrrd_header("uchar", "little", "raw", "line skip: 2\ndata file: lines.raw\n"));
  expect_same(barcast::read_nrrd(dir / "lines.nhdr"), expected);
  // gzip detached.
  write_file(dir / "data.raw.gz", gzip(encode(expected, SampleType::f64, true)));
  write_file(dir / "gz.nhdr", nrrd_header("double", "big", "gz", "data file: data.raw.gz\n"));
  expect_same(barcast::read_nrrd(dir / "gz.nhdr"), expected);
  // The data file is missing / short: the header names it.
  write_file(dir / "missing.nhdr", nrrd_header("uchar", "little", "raw", "data file: nothere.raw\n"));
  expect_error([&] { barcast::read_nrrd(dir / "missing.nhdr"); }, dir / "missing.nhdr" + ": line 8 (data file): ");
  write_file(dir / "short.raw", std::string(100, '\0'));
  write_file(dir / "short.nhdr", nrrd_header("uchar", "little", "raw", "data file: short.raw\n"));
  expect_error([&] { barcast::read_nrrd(dir / "short.nhdr"); }, "100 bytes of data, sizes 24x24x24 of u8 need 13824");
}

TEST(DenseRead, NrrdNegativeDirectionKeepsWorldPositions) {
  TempDir dir;
  // Values that say where they come from, so that a flip is visible.
  std::vector<double> values(24 * 24 * 24);
  for (int z = 0; z < 24; ++z)
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 24; ++x) values[x + 24 * (y + 24 * z)] = x + 100 * y + 10000 * z;
  write_file(dir / "flip.nrrd", nrrd_header("float", "little", "raw", "space directions: (-2,0,0) (0,1,0) (0,0,-1)\nspace origin: (10,0,5)\n\n") +
                                    encode(values, SampleType::f32, false));
  DenseVolume v = barcast::read_nrrd(dir / "flip.nrrd");
  EXPECT_EQ(v.spacing, glm::dvec3(2, 1, 1));
  EXPECT_EQ(v.origin, glm::dvec3(10 - 46, 0, 5 - 23));
  // Sample (x, y, z) of the file lies at (10 - 2x, y, 5 - z); find it there.
  for (int z = 0; z < 24; z += 5)
    for (int y = 0; y < 24; y += 3)
      for (int x = 0; x < 24; x += 2) {
        glm::dvec3 world(10 - 2.0 * x, y, 5 - z);
        glm::ivec3 i = glm::ivec3(glm::round((world - v.origin) / v.spacing));
        EXPECT_EQ(v.values[i.x + 24 * (i.y + 24 * i.z)], float(values[x + 24 * (y + 24 * z)]));
      }
}

TEST(DenseRead, NrrdErrorsNameTheLine) {
  TempDir dir;
  const std::string path = dir / "vol.nrrd";
  auto with = [&](const std::string& text) { write_file(path, text); };
  with("NRRD0004\ntype: float\ndimension: 3\nsizes: 24 24\nendian: little\nencoding: raw\n\n");
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 4 (sizes): expected 3 sizes, got 2");
  with("NRRD0004\ntype: float\ndimension: 2\nsizes: 24 24\nendian: little\nencoding: raw\n\n");
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 3 (dimension): a volume needs dimension 3, got 2");
  with(nrrd_header("float", "little", "raw", "space directions: (1,0.2,0) (0,1,0) (0,0,1)\n\n"));
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 8 (space directions): axis 0 direction (1,0.2,0) is not along x");
  with(nrrd_header("complex", "little", "raw", "\n"));
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 3 (type): unsupported type 'complex'");
  with(nrrd_header("float", "little", "bzip2", "\n"));
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 7 (encoding): unsupported encoding 'bzip2'");
  with("NRRD0004\ntype: float\ndimension: 3\nsizes: 24 24 24\nencoding: raw\n\n");
  expect_error([&] { barcast::read_nrrd(path); }, path + ": header: no 'endian' field");
  with(nrrd_header("float", "little", "raw", "sizes: 1 1 1\n\n"));
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 8 (sizes): given twice (first on line 5)");
  with(nrrd_header("float", "little", "raw", "this is not a field\n\n"));
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 8: expected 'field: value'");
  with("P6\n24 24\n255\n");
  expect_error([&] { barcast::read_nrrd(path); }, path + ": line 1: not a NRRD file");
  // A header claiming a huge volume over a tiny file fails before allocating.
  with("NRRD0004\ntype: double\ndimension: 3\nsizes: 100000 100000 100\nendian: little\nencoding: raw\n\nxx");
  expect_error([&] { barcast::read_nrrd(path); }, "2 bytes of data");
  with("NRRD0004\ntype: double\ndimension: 3\nsizes: 100000 100000 100\nendian: little\nencoding: gzip\n\nxx");
  expect_error([&] { barcast::read_nrrd(path); }, "gzip data of 2 bytes cannot hold");
}

TEST(DenseRead, InrFloatAndBigEndianAndGzip) {
  TempDir dir;
  const DenseVolume b = ball();
  write_file(dir / "a.inr", inr_header("float", 32, "decm", "VX=0.5\nVY=0.75\nVZ=2\nTX=1\nTY=-2\nTZ=3\n#GEOMETRY=CARTESIAN\n") +
                                encode(as_doubles(b.values), SampleType::f32, false));
  DenseVolume v = barcast::read_inr(dir / "a.inr");
  expect_same(v, as_doubles(b.values));
  EXPECT_EQ(v.spacing, glm::dvec3(0.5, 0.75, 2));
  EXPECT_EQ(v.origin, glm::dvec3(1, -2, 3));
  const auto ints = ball_ints(65535);
  write_file(dir / "b.inr", inr_header("unsigned fixed", 16, "sun") + encode(ints, SampleType::u16, true));
  DenseVolume u = barcast::read_dense_volume(dir / "b.inr", std::nullopt);
  expect_same(u, ints);
  EXPECT_EQ(u.source_type, SampleType::u16);
  const auto signed_ints = ball_ints(-100);
  write_file(dir / "c.inr", inr_header("signed fixed", 8, "pc") + encode(signed_ints, SampleType::i8, false));
  expect_same(barcast::read_inr(dir / "c.inr"), signed_ints);
  write_file(dir / "d.inr.gz", gzip(inr_header("float", 64, "sgi") + encode(as_doubles(b.values), SampleType::f64, true)));
  expect_same(barcast::read_dense_volume(dir / "d.inr.gz", std::nullopt), as_doubles(b.values));
  // Errors.
  write_file(dir / "e.inr", inr_header("unsigned fixed", 12, "decm") + std::string(100, '\0'));
  expect_error([&] { barcast::read_inr(dir / "e.inr"); }, dir / "e.inr" + ": header line 7 (PIXSIZE): 12 bits is not supported");
  write_file(dir / "f.inr", inr_header("float", 32, "decm") + std::string(100, '\0'));
  expect_error([&] { barcast::read_inr(dir / "f.inr"); }, dir / "f.inr" + ": byte offset 256: file has 100 bytes of data, 24x24x24 of f32 needs 55296");
}

TEST(DenseRead, NpyCAndFortranOrder) {
  TempDir dir;
  // Distinct values so that any mix-up of axes shows.
  std::vector<double> xyz(24 * 24 * 24);
  for (std::size_t i = 0; i < xyz.size(); ++i) xyz[i] = double(i % 65521);
  // C order, shape (nz, ny, nx): the file is x fastest.
  write_file(dir / "c.npy", npy("<u2", false, "(24, 24, 24)", encode(xyz, SampleType::u16, false)));
  expect_same(barcast::read_npy(dir / "c.npy"), xyz);
  // Non-cubic: C order shape (2, 3, 4) is nx=4, ny=3, nz=2; fortran (4, 3, 2) is the same volume.
  std::vector<double> small(24);
  for (int i = 0; i < 24; ++i) small[i] = i * 0.5 - 3;
  write_file(dir / "s.npy", npy(">f8", false, "(2, 3, 4)", encode(small, SampleType::f64, true), 2));
  DenseVolume s = barcast::read_dense_volume(dir / "s.npy", std::nullopt);
  EXPECT_EQ(s.dims, glm::ivec3(4, 3, 2));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(s.values[i], float(small[i]));
  write_file(dir / "f.npy", npy("<f4", true, "(4, 3, 2)", encode(small, SampleType::f32, false), 3));
  DenseVolume f = barcast::read_npy(dir / "f.npy");
  EXPECT_EQ(f.dims, glm::ivec3(4, 3, 2));
  EXPECT_EQ(f.values, s.values);
  write_file(dir / "i.npy", npy("|i1", false, "(2, 3, 4)", encode(small, SampleType::i8, false)));
  EXPECT_EQ(barcast::read_npy(dir / "i.npy").values[1], -2.0f);  // -2.5 truncated to -2
  // Errors.
  write_file(dir / "a.npy", npy("<c8", false, "(2, 3, 4)", std::string(192, '\0')));
  expect_error([&] { barcast::read_npy(dir / "a.npy"); }, dir / "a.npy" + ": header: unsupported dtype '<c8'");
  write_file(dir / "b.npy", npy("<f4", false, "(4, 6)", std::string(96, '\0')));
  expect_error([&] { barcast::read_npy(dir / "b.npy"); }, dir / "b.npy" + ": header: shape has 2 dimensions, a volume needs 3");
  write_file(dir / "d.npy", npy("<f4", false, "(2, 3, 4)", std::string(95, '\0')));
  expect_error([&] { barcast::read_npy(dir / "d.npy"); }, dir / "d.npy" + ": byte offset 128: file has 95 bytes of data, shape 4x3x2 of <f4 needs 96");
}

void write_tiff_stack(const std::string& path, int w, int h, int pages, const std::function<int(int, int, int)>& value) {
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out);
  ASSERT_TRUE(out->supports("multiimage"));
  std::vector<OIIO::ImageSpec> specs(pages, OIIO::ImageSpec(w, h, 1, OIIO::TypeDesc::UINT8));
  ASSERT_TRUE(out->open(path, pages, specs.data())) << out->geterror();
  for (int z = 0; z < pages; ++z) {
    if (z > 0) ASSERT_TRUE(out->open(path, specs[z], OIIO::ImageOutput::AppendSubimage)) << out->geterror();
    std::vector<unsigned char> pixels(w * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) pixels[x + w * y] = (unsigned char)value(x, y, z);
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, pixels.data()));
  }
  ASSERT_TRUE(out->close());
}

TEST(DenseRead, ImageStacks) {
  TempDir dir;
  auto value = [](int x, int y, int z) { return (x * 7 + y * 13 + z * 71) % 256; };
  const std::string tif = dir / "stack.tif";
  write_tiff_stack(tif, 5, 4, 3, value);
  DenseVolume v = barcast::read_dense_volume(tif, std::nullopt);
  ASSERT_EQ(v.dims, glm::ivec3(5, 4, 3));
  EXPECT_EQ(v.source_type, SampleType::u8);
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 5; ++x) EXPECT_FLOAT_EQ(v.values[x + 5 * (y + 4 * z)], value(x, y, z) / 255.0f);
  // A list of 2-D images, one slice each; the first channel of RGB.
  std::vector<std::string> pngs;
  for (int z = 0; z < 2; ++z) {
    pngs.push_back(dir / ("s" + std::to_string(z) + ".png"));
    auto out = OIIO::ImageOutput::create(pngs.back());
    ASSERT_TRUE(out->open(pngs.back(), OIIO::ImageSpec(5, 4, 3, OIIO::TypeDesc::UINT8)));
    std::vector<unsigned char> rgb(5 * 4 * 3);
    for (int i = 0; i < 20; ++i) {
      rgb[3 * i] = (unsigned char)value(i % 5, i / 5, z);
      rgb[3 * i + 1] = 255;
      rgb[3 * i + 2] = 9;
    }
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, rgb.data()));
    out->close();
  }
  DenseVolume p = barcast::read_image_stack(pngs);
  ASSERT_EQ(p.dims, glm::ivec3(5, 4, 2));
  for (int i = 0; i < 40; ++i) EXPECT_FLOAT_EQ(p.values[i], v.values[i]);
  // Slices of different sizes.
  write_tiff_stack(dir / "big.tif", 6, 4, 1, value);
  expect_error([&] { barcast::read_image_stack({pngs[0], dir / "big.tif"}); }, dir / "big.tif" + ": slice is 6x4, the first is 5x4");
  expect_error([&] { barcast::read_dense_volume(dir / "x.qqq", std::nullopt); }, "no such file");
  write_file(dir / "x.qqq", "abc");
  expect_error([&] { barcast::read_dense_volume(dir / "x.qqq", std::nullopt); }, "unknown volume format '.qqq'");
}

// ---- truncated and garbage files

struct Sample {
  std::string name;  ///< file name, with the format's extension
  std::string bytes;
  std::function<void(const std::string&)> read;
};

std::vector<Sample> valid_samples(const TempDir& dir) {
  const DenseVolume b = ball(glm::ivec3(24));
  std::vector<Sample> s;
  auto dispatch = [](const std::string& p) { barcast::read_dense_volume(p, std::nullopt); };
  s.push_back({"f.raw", encode(ball_ints(1000), SampleType::u16, true),
               [](const std::string& p) { barcast::read_raw(p, {glm::ivec3(24), SampleType::u16, true, 0}); }});
  s.push_back({"r.nrrd", nrrd_header("float", "little", "raw", "spacings: 1 1 1\nspace origin: (0,0,0)\n\n") +
                             encode(as_doubles(b.values), SampleType::f32, false), dispatch});
  s.push_back({"g.nrrd", nrrd_header("ushort", "big", "gzip", "\n") + gzip(encode(ball_ints(1000), SampleType::u16, true)), dispatch});
  s.push_back({"i.inr", inr_header("float", 32, "decm", "VX=1\n") + encode(as_doubles(b.values), SampleType::f32, false), dispatch});
  s.push_back({"j.inr.gz", gzip(inr_header("unsigned fixed", 8, "decm") + encode(ball_ints(200), SampleType::u8, false)), dispatch});
  s.push_back({"n.npy", npy("<f4", false, "(24, 24, 24)", encode(as_doubles(b.values), SampleType::f32, false)), dispatch});
  s.push_back({"m.npy", npy(">u2", true, "(24, 24, 24)", encode(ball_ints(1000), SampleType::u16, true), 2), dispatch});
  write_tiff_stack(dir / "t.tif", 24, 24, 3, [](int x, int y, int z) { return (x + y + z) * 5; });
  s.push_back({"t.tif", read_file(dir / "t.tif"), dispatch});
  return s;
}

/// Lengths at which to cut a file of `size` bytes: every length through the first 300 bytes (all
/// of every header), then a spread through the data.
std::vector<std::size_t> cut_lengths(std::size_t size) {
  std::vector<std::size_t> out;
  for (std::size_t n = 0; n < std::min<std::size_t>(size, 300); ++n) out.push_back(n);
  for (std::size_t n = 300; n < size; n += std::max<std::size_t>(1, size / 97)) out.push_back(n);
  for (std::size_t k = 1; k <= 16 && k < size; ++k) out.push_back(size - k);
  return out;
}

TEST(DenseFuzz, TruncatedFilesFailNamingTheFile) {
  TempDir dir;
  for (const Sample& s : valid_samples(dir)) {
    SCOPED_TRACE(s.name);
    const std::string path = dir / s.name;
    write_file(path, s.bytes);
    ASSERT_NO_THROW(s.read(path)) << "the untouched file must read";
    for (std::size_t n : cut_lengths(s.bytes.size())) {
      SCOPED_TRACE("cut at " + std::to_string(n) + " of " + std::to_string(s.bytes.size()));
      write_file(path, s.bytes.substr(0, n));
      expect_error([&] { s.read(path); }, path);
    }
  }
}

TEST(DenseFuzz, GarbageFailsNamingTheFile) {
  TempDir dir;
  std::mt19937 rng(12345);
  const std::vector<std::string> names = {"g.nrrd", "g.nhdr", "g.inr", "g.inr.gz", "g.npy", "g.tif", "g.png", "g.exr"};
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const std::string path = dir / name;
    for (std::size_t len : {0, 1, 7, 64, 256, 300, 1000, 5000, 70000}) {
      std::string bytes(len, '\0');
      for (char& c : bytes) c = char(rng());
      write_file(path, bytes);
      expect_error([&] { barcast::read_dense_volume(path, std::nullopt); }, path);
    }
  }
  // Garbage after a valid magic.
  for (const auto& [name, magic] : std::vector<std::pair<std::string, std::string>>{
           {"m.nrrd", "NRRD0004\n"}, {"m.inr", "#INRIMAGE-4#{\n"}, {"m.npy", std::string("\x93NUMPY\x01\x00", 8)}}) {
    SCOPED_TRACE(name);
    const std::string path = dir / name;
    for (std::size_t len : {1, 10, 100, 300, 3000}) {
      std::string bytes = magic;
      for (std::size_t i = 0; i < len; ++i) bytes += char(rng());
      write_file(path, bytes);
      expect_error([&] { barcast::read_dense_volume(path, std::nullopt); }, path);
    }
  }
}

TEST(DenseFuzz, CorruptedHeadersNeverCrash) {
  // Random byte changes in the first 300 bytes (the headers): either a volume or a barcast::Error
  // naming the file, never a crash, another exception or an absurd allocation.
  TempDir dir;
  std::mt19937 rng(777);
  for (const Sample& s : valid_samples(dir)) {
    SCOPED_TRACE(s.name);
    const std::string path = dir / s.name;
    for (int trial = 0; trial < 150; ++trial) {
      std::string bytes = s.bytes;
      const int changes = 1 + int(rng() % 4);
      for (int k = 0; k < changes; ++k) {
        std::size_t at = rng() % std::min<std::size_t>(bytes.size(), 300);
        bytes[at] = (rng() % 2) ? char(rng()) : "0123456789 x:\n(),"[rng() % 17];
      }
      write_file(path, bytes);
      expect_ok_or_error([&] { s.read(path); }, path);
    }
  }
}

// ---- conversion

std::size_t nonzero(const DenseVolume& v) {
  return std::size_t(std::count_if(v.values.begin(), v.values.end(), [](float x) { return x != 0; }));
}

TEST(DenseToGrid, FogMatchesTheDenseValues) {
  DenseVolume v = ball();
  v.source = "ball.nrrd";
  v.spacing = glm::dvec3(0.5);
  v.origin = glm::dvec3(-3, 1, 2);
  barcast::ConversionReport report;
  auto grid = barcast::dense_to_fog(v, {}, &report);
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(grid->getName(), "density");
  EXPECT_EQ(grid->activeVoxelCount(), nonzero(v));
  EXPECT_EQ(report.active_voxels, nonzero(v));
  EXPECT_NEAR(grid->voxelSize()[0], 0.5, 1e-12);
  const openvdb::Vec3d w = grid->indexToWorld(openvdb::Vec3d(0, 0, 0));
  EXPECT_NEAR(w.x(), -3, 1e-12);
  EXPECT_NEAR(w.y(), 1, 1e-12);
  EXPECT_NEAR(w.z(), 2, 1e-12);
  auto acc = grid->getConstAccessor();
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*grid);
  for (int z = 0; z < 24; ++z)
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 24; ++x) {
        const float d = v.values[x + 24 * (y + 24 * z)];
        ASSERT_EQ(acc.getValue(openvdb::Coord(x, y, z)), d);
        // World sampling at the voxel's centre.
        ASSERT_NEAR(sampler.wsSample(openvdb::Vec3d(-3 + 0.5 * x, 1 + 0.5 * y, 2 + 0.5 * z)), d, 1e-6);
      }
  EXPECT_EQ(acc.getValue(openvdb::Coord(-1, 0, 0)), 0.0f);
  EXPECT_EQ(report.dense_bytes, 24u * 24 * 24 * 4);
  EXPECT_GT(report.grid_bytes, 0u);
  std::printf("[ memory ] ball 24^3 fog: dense %llu bytes, grid %llu bytes, %llu active voxels, %llu leaves\n",
              (unsigned long long)report.dense_bytes, (unsigned long long)report.grid_bytes,
              (unsigned long long)report.active_voxels, (unsigned long long)report.leaf_nodes);
}

TEST(DenseToGrid, FogScaleOffsetBackgroundAndName) {
  DenseVolume v = ball();
  barcast::DenseToGridOptions o;
  o.scale = 2;
  o.offset = -1;
  o.background = -1;  // value' of empty voxels
  o.name = "ct";
  o.voxel_size = 0.1;
  v.spacing = glm::dvec3(1, 2, 3);
  auto grid = barcast::dense_to_fog(v, o);
  EXPECT_EQ(grid->getName(), "ct");
  EXPECT_EQ(grid->background(), -1.0f);
  EXPECT_EQ(grid->activeVoxelCount(), nonzero(v));
  EXPECT_NEAR(grid->voxelSize()[2], 0.1, 1e-12);
  EXPECT_EQ(grid->getConstAccessor().getValue(openvdb::Coord(11, 11, 11)), float(double(v.values[11 + 24 * (11 + 24 * 11)]) * 2 - 1));
  // Non-uniform spacing from the file: a scale-translate map.
  auto nonuniform = barcast::dense_to_fog(v, {});
  EXPECT_NEAR(nonuniform->voxelSize()[1], 2, 1e-12);
  EXPECT_NEAR(nonuniform->voxelSize()[2], 3, 1e-12);
}

TEST(DenseToGrid, ToleranceMakesTilesAndSavesMemory) {
  // 64^3: a 32^3 block of 0.5 with +-1e-4 noise, aligned on leaves, in zeros.
  DenseVolume v;
  v.source = "block.raw";
  v.dims = glm::ivec3(64);
  v.values.assign(64 * 64 * 64, 0.0f);
  std::mt19937 rng(5);
  for (int z = 16; z < 48; ++z)
    for (int y = 16; y < 48; ++y)
      for (int x = 16; x < 48; ++x) v.values[x + 64 * (y + 64 * z)] = 0.5f + float(int(rng() % 201) - 100) * 1e-6f;
  barcast::ConversionReport exact, pruned;
  auto a = barcast::dense_to_fog(v, {}, &exact);
  barcast::DenseToGridOptions o;
  o.tolerance = 1e-3f;
  auto b = barcast::dense_to_fog(v, o, &pruned);
  EXPECT_EQ(exact.tiles, 0u);
  EXPECT_EQ(exact.leaf_nodes, 64u);
  EXPECT_EQ(exact.active_voxels, 32u * 32 * 32);
  EXPECT_GE(pruned.tiles, 1u);
  EXPECT_EQ(pruned.leaf_nodes, 0u);
  EXPECT_EQ(pruned.active_voxels, 32u * 32 * 32);
  // The 64 leaves (512 floats each) are gone; what is left is the tree's fixed upper nodes.
  EXPECT_GE(exact.grid_bytes - pruned.grid_bytes, 64u * 512 * 4);
  EXPECT_NEAR(b->getConstAccessor().getValue(openvdb::Coord(20, 30, 40)), 0.5f, 1e-3f);
  // Values within tolerance of the background become inactive.
  o.tolerance = 0.6f;
  EXPECT_EQ(barcast::dense_to_fog(v, o)->activeVoxelCount(), 0u);
  std::printf("[ memory ] 64^3 block fog: dense %llu bytes; grid tolerance 0: %llu bytes (%llu leaves), tolerance 1e-3: %llu bytes (%llu tiles)\n",
              (unsigned long long)exact.dense_bytes, (unsigned long long)exact.grid_bytes, (unsigned long long)exact.leaf_nodes,
              (unsigned long long)pruned.grid_bytes, (unsigned long long)pruned.tiles);
  // A bigger, sparser case for the figures: a ball of radius 40 in 192^3.
  barcast::ConversionReport big;
  barcast::DenseToGridOptions coarse;
  coarse.tolerance = 0.01f;
  auto g = barcast::dense_to_fog(ball(glm::ivec3(192), 40), coarse, &big);
  EXPECT_LT(big.grid_bytes * 10, big.dense_bytes);
  std::printf("[ memory ] ball r=40 in 192^3 fog, tolerance 0.01: dense %llu bytes, grid %llu bytes, %llu active voxels, %llu leaves, %.3f s\n",
              (unsigned long long)big.dense_bytes, (unsigned long long)big.grid_bytes, (unsigned long long)big.active_voxels,
              (unsigned long long)big.leaf_nodes, big.seconds);
}

TEST(DenseToGrid, NonFiniteValuesAreErrorsNamingTheVoxel) {
  DenseVolume v = ball();
  v.source = "ct.raw";
  v.values[3 + 24 * (4 + 24 * 5)] = std::nanf("");
  EXPECT_EQ(barcast::find_non_finite(v), std::optional<std::size_t>(3 + 24 * (4 + 24 * 5)));
  expect_error([&] { barcast::dense_to_fog(v, {}); }, "ct.raw: voxel (3, 4, 5): value nan is not finite");
  expect_error([&] { barcast::dense_to_level_set(v, 0.5, 3, {}); }, "ct.raw: voxel (3, 4, 5)");
  v = ball();
  v.source = "ct.raw";
  barcast::DenseToGridOptions o;
  o.scale = 1e300;
  expect_error([&] { barcast::dense_to_fog(v, o); }, "is not finite as a float");
  o = {};
  o.tolerance = -1;
  expect_error([&] { barcast::dense_to_fog(v, o); }, "ct.raw: tolerance");
  v.values.pop_back();
  expect_error([&] { barcast::dense_to_fog(v, {}); }, "ct.raw: 13823 values, dims need 13824");
}

/// The first zero crossing of the level set from `centre` along `dir`, in world units.
double crossing(const openvdb::FloatGrid& grid, const openvdb::Vec3d& centre, openvdb::Vec3d dir, double max_r) {
  dir.normalize();
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(grid);
  const double step = grid.voxelSize()[0] * 0.05;
  double prev = s.wsSample(centre);
  for (double r = step; r < max_r; r += step) {
    double cur = s.wsSample(centre + dir * r);
    if ((prev < 0) != (cur < 0)) return r - step + step * prev / (prev - cur);
    prev = cur;
  }
  return -1;
}

std::vector<openvdb::Vec3d> directions() {
  std::vector<openvdb::Vec3d> out;
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) out.emplace_back(x, y, z);
  out.emplace_back(0.3, 0.7, -0.2);
  out.emplace_back(-0.9, 0.1, 0.4);
  return out;
}

TEST(DenseToGrid, LevelSetOfABall) {
  DenseVolume v = ball(glm::ivec3(24), 10);
  v.spacing = glm::dvec3(0.5);
  v.origin = glm::dvec3(-3, 1, 2);
  const double iso = 0.25, voxel = 0.5;
  const double r_iso = 10 * (1 - iso) * voxel;  // 3.75 world units
  barcast::ConversionReport report;
  auto grid = barcast::dense_to_level_set(v, iso, 3, {}, &report);
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_EQ(grid->getName(), "surface");
  EXPECT_NEAR(grid->background(), 3 * voxel, 1e-6);
  const openvdb::Vec3d centre(-3 + 11.5 * voxel, 1 + 11.5 * voxel, 2 + 11.5 * voxel);
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(*grid);
  EXPECT_LT(s.wsSample(centre), 0) << "inside (value > iso) is negative";
  EXPECT_GT(s.wsSample(centre + openvdb::Vec3d(r_iso + 1, 0, 0)), 0);
  EXPECT_GT(s.wsSample(openvdb::Vec3d(-3, 1, 2)), 0) << "the box's corner is outside";
  for (const auto& d : directions()) {
    const double r = crossing(*grid, centre, d, 8);
    EXPECT_NEAR(r, r_iso, 0.5 * voxel) << "direction " << d;
  }
  // The band: values are distances in world units, within half width voxels.
  for (auto it = grid->cbeginValueOn(); it; ++it) EXPECT_LE(std::abs(*it), 3 * voxel + 1e-4);
  EXPECT_GT(report.leaf_nodes, 0u);
  // Scale and offset apply before the iso value: value' = 2*value - 1 > -0.5 is the same surface.
  barcast::DenseToGridOptions o;
  o.scale = 2;
  o.offset = -1;
  o.name = "ball";
  auto same = barcast::dense_to_level_set(v, -0.5, 3, o);
  EXPECT_EQ(same->getName(), "ball");
  EXPECT_NEAR(crossing(*same, centre, {1, 0, 0}, 8), crossing(*grid, centre, {1, 0, 0}, 8), 1e-4);
}

TEST(DenseToGrid, LevelSetCavityIsOutside) {
  // A shell: 1 for 4 < r < 9 voxels, else 0. The hollow centre must be positive (outside).
  DenseVolume v;
  v.source = "shell.npy";
  v.dims = glm::ivec3(24);
  v.values.resize(24 * 24 * 24);
  for (int z = 0; z < 24; ++z)
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 24; ++x) {
        double r = std::sqrt((x - 11.5) * (x - 11.5) + (y - 11.5) * (y - 11.5) + (z - 11.5) * (z - 11.5));
        v.values[x + 24 * (y + 24 * z)] = (r > 4 && r < 9) ? 1.0f : 0.0f;
      }
  auto grid = barcast::dense_to_level_set(v, 0.5, 2, {});
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(*grid);
  EXPECT_GT(s.isSample(openvdb::Vec3d(11.5, 11.5, 11.5)), 0) << "cavity";
  EXPECT_LT(s.isSample(openvdb::Vec3d(11.5 + 6.5, 11.5, 11.5)), 0) << "shell";
  EXPECT_GT(s.isSample(openvdb::Vec3d(0, 0, 0)), 0) << "outside";
}

TEST(DenseToGrid, LevelSetClosesAtTheBox) {
  // Every voxel inside: the surface is the box, half a voxel beyond the outer voxel centres.
  DenseVolume v;
  v.dims = glm::ivec3(16, 12, 10);
  v.values.assign(16 * 12 * 10, 1.0f);
  auto grid = barcast::dense_to_level_set(v, 0.5, 3, {});
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(*grid);
  EXPECT_LT(s.isSample(openvdb::Vec3d(7.5, 5.5, 4.5)), 0);
  EXPECT_GT(s.isSample(openvdb::Vec3d(-2, 5.5, 4.5)), 0);
  EXPECT_GT(s.isSample(openvdb::Vec3d(7.5, 5.5, 12)), 0);
  const double r = crossing(*grid, openvdb::Vec3d(7.5, 5.5, 4.5), {1, 0, 0}, 12);
  EXPECT_NEAR(r, 8.0, 0.5);
}

TEST(DenseToGrid, LevelSetErrors) {
  DenseVolume v = ball();
  v.source = "ball.inr";
  expect_error([&] { barcast::dense_to_level_set(v, 2.0, 3, {}); }, "ball.inr: no voxel is inside the iso surface (value > 2)");
  expect_error([&] { barcast::dense_to_level_set(v, 0.5, 0.5f, {}); }, "ball.inr: narrow band half width 0.5");
  v.spacing = glm::dvec3(1, 1, 2);
  expect_error([&] { barcast::dense_to_level_set(v, 0.5, 3, {}); }, "ball.inr: spacing 1 x 1 x 2 is not uniform");
  barcast::DenseToGridOptions o;
  o.voxel_size = 0.25;
  EXPECT_NEAR(barcast::dense_to_level_set(v, 0.5, 3, o)->voxelSize()[2], 0.25, 1e-12);
}

}  // namespace
