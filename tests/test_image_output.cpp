// Tests for barcast::write_image: the files it produces are read back with OpenImageIO and
// checked value by value, and its failure modes are checked for leftovers on disk.
#include "barcast/image_output.h"

#include <sys/stat.h>
#include <unistd.h>

#include <OpenColorIO/OpenColorIO.h>
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "barcast/error.h"
#include "barcast/frame_buffer.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
namespace OCIO = OCIO_NAMESPACE;
using barcast::Error;
using barcast::FrameBuffer;
using barcast::ImageWriteOptions;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

using barcast::testing::TempDir;

/// Sets (or, with nullopt, unsets) an environment variable and restores it on destruction.
struct ScopedEnv {
  std::string name;
  std::optional<std::string> saved;
  ScopedEnv(std::string n, std::optional<std::string> value) : name(std::move(n)) {
    if (const char* old = std::getenv(name.c_str())) saved = old;
    if (value) ::setenv(name.c_str(), value->c_str(), 1);
    else ::unsetenv(name.c_str());
  }
  ~ScopedEnv() {
    if (saved) ::setenv(name.c_str(), saved->c_str(), 1);
    else ::unsetenv(name.c_str());
  }
};

/// Every test starts from an environment that does not choose the config, whatever the
/// developer's shell has set, so the shipped config is what write_image finds.
class ImageOutput : public ::testing::Test {
 protected:
  ScopedEnv ocio_{"OCIO", std::nullopt};
  ScopedEnv data_dir_{"BARCAST_DATA_DIR", std::nullopt};
  TempDir dir_;
};

/// Reads an image back as floats (integer formats normalised to 0..1) with its spec.
struct ReadBack {
  OIIO::ImageSpec spec;
  std::vector<float> pixels;
  float at(int x, int y, int c) const {
    return pixels[(size_t(y) * spec.width + x) * spec.nchannels + c];
  }
  /// Integer code value of an 8- or 16-bit file, undoing OIIO's normalisation.
  int code(int x, int y, int c) const {
    const double max = spec.format == OIIO::TypeUInt16 ? 65535.0 : 255.0;
    return int(std::lround(at(x, y, c) * max));
  }
};

ReadBack read_back(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw std::runtime_error("cannot open " + path + ": " + OIIO::geterror());
  ReadBack r;
  r.spec = in->spec();
  r.pixels.resize(size_t(r.spec.image_pixels()) * r.spec.nchannels);
  if (!in->read_image(0, 0, 0, r.spec.nchannels, OIIO::TypeFloat, r.pixels.data()))
    throw std::runtime_error("cannot read " + path + ": " + in->geterror());
  return r;
}

std::string file_contents(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

/// A w x h frame whose every pixel is opaque scene-linear grey `v`.
FrameBuffer grey_frame(int w, int h, float v) {
  FrameBuffer fb;
  fb.resize(w, h);
  for (size_t i = 0; i < fb.r.size(); ++i) {
    fb.r[i] = fb.g[i] = fb.b[i] = v;
    fb.a[i] = 1.0f;
  }
  return fb;
}

/// sRGB 8-bit code value of a linear value, straight from IEC 61966-2-1, as an independent check
/// of what the shipped config's "Standard" view does.
int srgb8(double linear) {
  const double v = linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
  return int(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

/// Writes a copy of the shipped config whose only display, "RawOnly", has only the "Raw" view:
/// a config written through the OCIO API, so the test does not depend on the file's layout.
std::string write_raw_only_config(const std::string& path) {
  OCIO::ConfigRcPtr config =
      OCIO::Config::CreateFromFile(barcast::resolve_ocio_config({}).c_str())->createEditableCopy();
  config->clearDisplays();
  config->addDisplayView("RawOnly", "Raw", "Raw", "");
  config->setActiveDisplays("RawOnly");
  config->setActiveViews("Raw");
  config->validate();
  std::ofstream f(path);
  config->serialize(f);
  return path;
}

}  // namespace

TEST(FrameBuffer, ResizeFillsNoHitValues) {
  FrameBuffer fb;
  fb.resize(3, 2);
  EXPECT_EQ(fb.width, 3);
  EXPECT_EQ(fb.height, 2);
  EXPECT_EQ(fb.index(2, 1), 5u);
  for (const auto* c : {&fb.r, &fb.g, &fb.b, &fb.a, &fb.nx, &fb.ny, &fb.nz, &fb.px, &fb.py, &fb.pz, &fb.id})
    EXPECT_EQ(*c, barcast::AovChannel<float>(6, 0.0f));
  EXPECT_EQ(fb.z, barcast::AovChannel<float>(6, kInf));
  EXPECT_THROW(fb.resize(-1, 2), std::invalid_argument);
}

TEST_F(ImageOutput, ExrRoundTripsEveryChannelAsFloat) {
  FrameBuffer fb;
  fb.resize(3, 2);
  barcast::AovChannel<float>* channels[] = {&fb.r,  &fb.g,  &fb.b,  &fb.a,  &fb.z,  &fb.nx,
                                    &fb.ny, &fb.nz, &fb.px, &fb.py, &fb.pz, &fb.id};
  // Distinct, non-representable-in-half values per channel and pixel; pixel (2,1) is a miss.
  for (size_t c = 0; c < std::size(channels); ++c)
    for (size_t i = 0; i < 5; ++i) (*channels[c])[i] = float(c) + 0.1234567f * float(i + 1);
  fb.z[1] = kInf;  // a hit pixel may still carry infinite depth (e.g. an environment)

  const std::string path = dir_ / "aov.EXR";  // extension match is case-insensitive
  barcast::write_image(fb, path, {});
  const ReadBack img = read_back(path);

  EXPECT_EQ(img.spec.width, 3);
  EXPECT_EQ(img.spec.height, 2);
  EXPECT_EQ(img.spec.format, OIIO::TypeFloat);
  for (const OIIO::TypeDesc& t : img.spec.channelformats) EXPECT_EQ(t, OIIO::TypeFloat);
  EXPECT_EQ(img.spec.get_string_attribute("compression"), "zip");
  // EXR stores channels sorted by name; OIIO lists them R,G,B,A,Z first, then the other
  // unlayered channels, then the layers — so this is the order every OIIO reader sees.
  const std::vector<std::string> expected_order = {"R",   "G",   "B",   "A",   "Z",   "id",
                                                   "N.x", "N.y", "N.z", "P.x", "P.y", "P.z"};
  EXPECT_EQ(img.spec.channelnames, expected_order);
  EXPECT_EQ(img.spec.alpha_channel, 3);
  EXPECT_EQ(img.spec.z_channel, 4);

  const char* names[] = {"R", "G", "B", "A", "Z", "N.x", "N.y", "N.z", "P.x", "P.y", "P.z", "id"};
  for (size_t c = 0; c < std::size(names); ++c) {
    const int file_channel = img.spec.channelindex(names[c]);
    ASSERT_GE(file_channel, 0) << names[c];
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 3; ++x)
        EXPECT_EQ(img.at(x, y, file_channel), (*channels[c])[fb.index(x, y)])
            << names[c] << " at " << x << "," << y;
  }
  EXPECT_EQ(img.at(1, 0, img.spec.channelindex("Z")), kInf);
  EXPECT_EQ(img.at(2, 1, img.spec.channelindex("Z")), kInf);
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"aov.EXR"});
}

TEST_F(ImageOutput, PngIsSrgbEncodedAndCompositedOverBackground) {
  FrameBuffer fb;
  fb.resize(3, 2);
  auto set = [&](int x, int y, float r, float g, float b, float a) {
    const size_t i = fb.index(x, y);
    fb.r[i] = r, fb.g[i] = g, fb.b[i] = b, fb.a[i] = a;
  };
  set(0, 0, 0.18f, 1.0f, 0.0f, 1.0f);   // opaque: background irrelevant
  set(1, 0, 0.09f, 0.5f, 0.0f, 0.5f);   // half coverage, premultiplied
  set(2, 0, 2.0f, -1.0f, 0.5f, 1.0f);   // out-of-range values clamp
  set(0, 1, 0.0f, 0.0f, 0.0f, 1.0f);    // opaque black hides the background
  // (1,1) and (2,1) are misses: pure background.
  ImageWriteOptions opt;
  opt.background[0] = 0.18f, opt.background[1] = 1.0f, opt.background[2] = 0.0f;

  const std::string path = dir_ / "beauty.png";
  barcast::write_image(fb, path, opt);
  const ReadBack img = read_back(path);

  ASSERT_EQ(img.spec.nchannels, 3);
  EXPECT_EQ(img.spec.format, OIIO::TypeUInt8);
  EXPECT_EQ(srgb8(0.18), 118);
  auto expect_rgb = [&](int x, int y, int r, int g, int b) {
    EXPECT_EQ(img.code(x, y, 0), r) << "R at " << x << "," << y;
    EXPECT_EQ(img.code(x, y, 1), g) << "G at " << x << "," << y;
    EXPECT_EQ(img.code(x, y, 2), b) << "B at " << x << "," << y;
  };
  expect_rgb(0, 0, 118, 255, 0);
  expect_rgb(1, 0, 118, 255, 0);  // 0.09 + 0.5 * 0.18 = 0.18; 0.5 + 0.5 * 1 = 1
  expect_rgb(2, 0, 255, 0, srgb8(0.5));
  expect_rgb(0, 1, 0, 0, 0);
  expect_rgb(1, 1, 118, 255, 0);
  expect_rgb(2, 1, 118, 255, 0);
}

TEST_F(ImageOutput, TiffIs16BitAndJpegIs8Bit) {
  const FrameBuffer fb = grey_frame(8, 8, 0.18f);
  barcast::write_image(fb, dir_ / "grey.tiff", {});
  barcast::write_image(fb, dir_ / "grey.JPG", {});

  const ReadBack tif = read_back(dir_ / "grey.tiff");
  ASSERT_EQ(tif.spec.nchannels, 3);
  EXPECT_EQ(tif.spec.format, OIIO::TypeUInt16);
  const double encoded = 1.055 * std::pow(0.18, 1.0 / 2.4) - 0.055;
  EXPECT_NEAR(tif.code(3, 3, 1), encoded * 65535.0, 1.0);  // OCIO's fast pow is ~1e-5 accurate

  const ReadBack jpg = read_back(dir_ / "grey.JPG");
  ASSERT_EQ(jpg.spec.nchannels, 3);
  EXPECT_EQ(jpg.spec.format, OIIO::TypeUInt8);
  EXPECT_NEAR(jpg.code(3, 3, 0), 118, 2);  // lossy, but a flat field survives nearly exactly
}

TEST_F(ImageOutput, ExplicitViewSelectsTransform) {
  const FrameBuffer fb = grey_frame(2, 2, 0.18f);
  ImageWriteOptions opt;
  opt.display = "sRGB";
  opt.view = "Raw";
  barcast::write_image(fb, dir_ / "raw.png", opt);
  EXPECT_EQ(read_back(dir_ / "raw.png").code(0, 0, 0), 46);  // round(0.18 * 255), no encoding

  opt.view = "NoSuchView";
  try {
    barcast::write_image(fb, dir_ / "bad.png", opt);
    FAIL() << "expected barcast::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir_ / "bad.png"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("NoSuchView"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("sRGB: Standard, Raw"), std::string::npos) << e.what();  // the choices
  }
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"raw.png"});
}

TEST_F(ImageOutput, OcioEnvironmentVariableIsHonoured) {
  const std::string raw_only = write_raw_only_config(dir_ / "raw_only.ocio");
  const FrameBuffer fb = grey_frame(2, 2, 0.18f);

  barcast::write_image(fb, dir_ / "shipped.png", {});
  EXPECT_EQ(read_back(dir_ / "shipped.png").code(0, 0, 0), 118);
  {
    ScopedEnv ocio("OCIO", raw_only);
    EXPECT_EQ(barcast::resolve_ocio_config({}), raw_only);
    barcast::write_image(fb, dir_ / "env.png", {});  // default display/view now RawOnly/Raw
    EXPECT_EQ(read_back(dir_ / "env.png").code(0, 0, 0), 46);

    // An explicit config wins over $OCIO.
    ImageWriteOptions opt;
    opt.ocio_config = fs::path(BARCAST_SOURCE_DATA_DIR) / "ocio/config.ocio";
    EXPECT_EQ(barcast::resolve_ocio_config(opt), opt.ocio_config);
    barcast::write_image(fb, dir_ / "explicit.png", opt);
    EXPECT_EQ(read_back(dir_ / "explicit.png").code(0, 0, 0), 118);
  }
  {
    ScopedEnv ocio("OCIO", dir_ / "missing.ocio");
    try {
      barcast::write_image(fb, dir_ / "broken.png", {});
      FAIL() << "expected barcast::Error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("missing.ocio"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("$OCIO"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir_ / "broken.png"));
  }
}

TEST_F(ImageOutput, ShippedConfigSearchOrder) {
  // Without $BARCAST_DATA_DIR: the installed copy if this build has one, else the source tree's.
  std::string compiled_in = std::string(BARCAST_SOURCE_DATA_DIR) + "/ocio/config.ocio";
#ifdef BARCAST_INSTALL_DATA_DIR
  if (fs::is_regular_file(std::string(BARCAST_INSTALL_DATA_DIR) + "/ocio/config.ocio"))
    compiled_in = std::string(BARCAST_INSTALL_DATA_DIR) + "/ocio/config.ocio";
#endif
  EXPECT_EQ(barcast::resolve_ocio_config({}), compiled_in);
  {
    // $BARCAST_DATA_DIR without a config falls through to the next candidate...
    ScopedEnv data("BARCAST_DATA_DIR", dir_.path.string());
    EXPECT_EQ(barcast::resolve_ocio_config({}), compiled_in);
    // ...and with one, takes precedence.
    fs::create_directories(dir_.path / "ocio");
    fs::copy_file(compiled_in, dir_.path / "ocio/config.ocio");
    EXPECT_EQ(barcast::resolve_ocio_config({}), (dir_.path / "ocio/config.ocio").string());
  }
}

TEST_F(ImageOutput, UnknownExtensionThrowsAndWritesNothing) {
  const FrameBuffer fb = grey_frame(2, 2, 0.5f);
  for (const char* name : {"out.bmp", "out.xyz", "no_extension"}) {
    try {
      barcast::write_image(fb, dir_ / name, {});
      FAIL() << "expected barcast::Error for " << name;
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(dir_ / name), std::string::npos) << msg;
      for (const char* ext : {".exr", ".png", ".tif", ".tiff", ".jpg", ".jpeg"})
        EXPECT_NE(msg.find(ext), std::string::npos) << msg;
    }
  }
  EXPECT_TRUE(dir_.entries().empty());
}

TEST_F(ImageOutput, MissingOrNonDirectoryParentThrowsAndLeavesNoFile) {
  const FrameBuffer fb = grey_frame(2, 2, 0.5f);
  std::ofstream(dir_ / "plain_file") << "x";
  for (const std::string& path : {dir_ / "no_such_dir/out.png", dir_ / "plain_file/out.exr"}) {
    try {
      barcast::write_image(fb, path, {});
      FAIL() << "expected barcast::Error for " << path;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"plain_file"});
}

TEST_F(ImageOutput, ReadOnlyDirectoryThrowsAndLeavesNoFile) {
  if (::geteuid() == 0) GTEST_SKIP() << "permission bits do not stop root";
  const fs::path locked = dir_.path / "locked";
  fs::create_directory(locked);
  fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
  const std::string path = (locked / "out.png").string();
  try {
    barcast::write_image(grey_frame(2, 2, 0.5f), path, {});
    FAIL() << "expected barcast::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  fs::permissions(locked, fs::perms::owner_all);
  EXPECT_TRUE(fs::is_empty(locked));
}

TEST_F(ImageOutput, ExistingFileIsReplacedAtomicallyAndSurvivesFailure) {
  const std::string path = dir_ / "frame.png";
  std::ofstream(path) << "previous frame";
  struct stat before {};
  ASSERT_EQ(::stat(path.c_str(), &before), 0);

  // A failure after the target exists (here: bad view) leaves it byte-for-byte intact.
  ImageWriteOptions bad;
  bad.view = "NoSuchView";
  EXPECT_THROW(barcast::write_image(grey_frame(2, 2, 0.18f), path, bad), Error);
  EXPECT_EQ(file_contents(path), "previous frame");

  // Success swaps in a new inode (rename, not an in-place rewrite a reader could see half-done).
  barcast::write_image(grey_frame(2, 2, 0.18f), path, {});
  struct stat after {};
  ASSERT_EQ(::stat(path.c_str(), &after), 0);
  EXPECT_NE(before.st_ino, after.st_ino);
  EXPECT_EQ(read_back(path).code(1, 1, 2), 118);
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"frame.png"});
}

TEST_F(ImageOutput, FailedRenameRemovesTheCompletedTemporary) {
  // The image is fully written to the temporary, then renaming it over a non-empty directory fails.
  const fs::path target = dir_.path / "frame.exr";
  fs::create_directories(target / "keep");
  try {
    barcast::write_image(grey_frame(2, 2, 0.18f), target.string(), {});
    FAIL() << "expected barcast::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(target.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(target / "keep"));
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"frame.exr"});
}

TEST_F(ImageOutput, InconsistentFrameIsRejected) {
  FrameBuffer fb = grey_frame(2, 2, 0.5f);
  fb.id.pop_back();
  try {
    barcast::write_image(fb, dir_ / "short.exr", {});
    FAIL() << "expected barcast::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'id'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(barcast::write_image(FrameBuffer{}, dir_ / "empty.png", {}), Error);
  EXPECT_TRUE(dir_.entries().empty());
}

TEST_F(ImageOutput, ChannelsNotRenderedAreLeftOut) {
  // A depth-and-normals frame (no colour, positions or ids): the EXR holds exactly those channels,
  // flags its depth, and a display image of it is refused.
  FrameBuffer fb;
  fb.resize(2, 2);
  for (auto* c : {&fb.r, &fb.g, &fb.b, &fb.a, &fb.px, &fb.py, &fb.pz, &fb.id}) c->clear();
  fb.z = {1.5f, kInf, 2.5f, 3.5f};
  fb.nz = {1, 0, 1, 1};
  barcast::write_image(fb, dir_ / "zn.exr", {});
  const ReadBack img = read_back(dir_ / "zn.exr");
  EXPECT_EQ(img.spec.channelnames, (std::vector<std::string>{"Z", "N.x", "N.y", "N.z"}));
  EXPECT_EQ(img.spec.z_channel, 0);
  EXPECT_EQ(img.spec.alpha_channel, -1);
  EXPECT_EQ(img.at(0, 1, img.spec.channelindex("Z")), 2.5f);
  EXPECT_EQ(img.at(1, 0, img.spec.channelindex("N.z")), 0.f);
  try {
    barcast::write_image(fb, dir_ / "zn.png", {});
    FAIL() << "expected barcast::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("colour channels"), std::string::npos) << e.what();
  }
  EXPECT_EQ(dir_.entries(), std::vector<std::string>{"zn.exr"});
}

TEST_F(ImageOutput, ExrCarriesTheCamera) {
  FrameBuffer fb = grey_frame(2, 2, 0.5f);
  ImageWriteOptions opt;
  opt.has_camera = true;
  for (int k = 0; k < 16; ++k) opt.world_to_camera[k] = float(k) + 0.5f, opt.world_to_ndc[k] = -float(k);
  barcast::write_image(fb, dir_ / "cam.exr", opt);
  auto in = OIIO::ImageInput::open(dir_ / "cam.exr");
  ASSERT_TRUE(in);
  const OIIO::ParamValue* w2c = in->spec().find_attribute("worldtocamera", OIIO::TypeMatrix);
  const OIIO::ParamValue* w2s = in->spec().find_attribute("worldtoscreen", OIIO::TypeMatrix);
  ASSERT_TRUE(w2c && w2s);
  for (int k = 0; k < 16; ++k) {
    EXPECT_EQ(static_cast<const float*>(w2c->data())[k], opt.world_to_camera[k]);
    EXPECT_EQ(static_cast<const float*>(w2s->data())[k], opt.world_to_ndc[k]);
  }
}

TEST_F(ImageOutput, ReplacingKeepsPermissionsAndFollowsSymlinks) {
  FrameBuffer fb = grey_frame(2, 2, 0.5f);
  const std::string real = dir_ / "real.exr", link = dir_ / "link.exr";
  barcast::write_image(fb, real, {});
  fs::permissions(real, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  fs::create_symlink(real, link);
  barcast::write_image(grey_frame(2, 2, 0.25f), link, {});
  EXPECT_TRUE(fs::is_symlink(link));  // the link survives; the file it points to was replaced
  EXPECT_EQ(fs::status(real).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  const ReadBack img = read_back(real);
  EXPECT_EQ(img.at(0, 0, img.spec.channelindex("R")), 0.25f);
}

TEST_F(ImageOutput, ConcurrentWritesAreIndependent) {
  const std::string raw_only = write_raw_only_config(dir_ / "raw_only.ocio");
  const FrameBuffer fb = grey_frame(16, 16, 0.18f);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&, t] {
      ImageWriteOptions opt;
      if (t % 2) opt.ocio_config = raw_only;
      barcast::write_image(fb, dir_ / ("t" + std::to_string(t) + ".png"), opt);
    });
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < 8; ++t)
    EXPECT_EQ(read_back(dir_ / ("t" + std::to_string(t) + ".png")).code(5, 5, 0), t % 2 ? 46 : 118);
  EXPECT_EQ(dir_.entries().size(), 9u);  // eight images plus the config, no temporaries
}
