// Tests for the texture tools (barcast::make_texture, barcast::make_contour_texture,
// contour_alpha): the files are read back with OpenImageIO level by level and compared with the
// inputs and with analytic distances; failures are checked for their messages and for leftovers.
#include <OpenImageIO/imageio.h>
#include <OpenImageIO/texture.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "barcast/contour_texture.h"
#include "barcast/error.h"
#include "barcast/texture_make.h"
#include "error_of.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using barcast::testing::error_of;
using barcast::testing::TempDir;

namespace {

/// An image as rows of interleaved float channels.
struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;
  float at(int x, int y, int c = 0) const { return pixels[(size_t(y) * size_t(width) + size_t(x)) * size_t(channels) + size_t(c)]; }
};

/// Writes `image` to `path` stored as `type` (OIIO quantises floats in [0,1] to integer types).
void write_input(const std::string& path, const Image& image, OIIO::TypeDesc type,
                 const std::vector<std::string>& channel_names = {}) {
  OIIO::ImageSpec spec(image.width, image.height, image.channels, type);
  if (!channel_names.empty()) spec.channelnames = channel_names;
  if (image.channels == 4) spec.alpha_channel = 3;
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out && out->open(path, spec) && out->write_image(OIIO::TypeFloat, image.pixels.data()) && out->close())
      << OIIO::geterror();
}

/// A texture file's header facts and one MIP level's pixels, read without the ImageCache (files
/// are rewritten under the same names between checks).
struct Level {
  OIIO::ImageSpec spec;
  Image image;
};
Level read_level(const std::string& path, int level) {
  Level result;
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path);
  if (!in || !in->seek_subimage(0, level)) throw std::runtime_error(path + ": cannot read level " + std::to_string(level));
  result.spec = in->spec();
  result.image.width = result.spec.width, result.image.height = result.spec.height, result.image.channels = result.spec.nchannels;
  result.image.pixels.resize(size_t(result.spec.image_pixels()) * size_t(result.spec.nchannels));
  if (!in->read_image(0, level, 0, result.spec.nchannels, OIIO::TypeFloat, result.image.pixels.data()))
    throw std::runtime_error(path + ": " + in->geterror());
  return result;
}

int count_levels(const std::string& path) {
  std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(path);
  int n = 0;
  while (in && in->seek_subimage(0, n)) ++n;
  return n;
}

/// The MIP chain OIIO's make_texture writes: halve (rounding down, at least 1) until 1x1.
std::vector<std::pair<int, int>> mip_sizes(int width, int height) {
  std::vector<std::pair<int, int>> sizes{{width, height}};
  while (width > 1 || height > 1) {
    width = std::max(1, width / 2), height = std::max(1, height / 2);
    sizes.emplace_back(width, height);
  }
  return sizes;
}

/// A smooth RGB image with values spread over [0,1].
Image gradient(int width, int height) {
  Image image{width, height, 3, {}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float u = (x + 0.5f) / float(width), v = (y + 0.5f) / float(height);
      image.pixels.insert(image.pixels.end(), {u, v, 0.5f + 0.5f * std::sin(7 * u + 3 * v)});
    }
  return image;
}

double srgb_to_linear(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }

// ---- make_texture

TEST(MakeTexture, TiledMipMappedWithWrapModesAndLevelZeroEqualToTheInput) {
  TempDir dir;
  const Image input = gradient(96, 40);  // not a power of two: odd levels round down
  write_input(dir / "in.exr", input, OIIO::TypeFloat);
  barcast::TextureMakeOptions options;
  options.wrap = "periodic,clamp";
  options.tile_size = 32;
  barcast::TextureMakeReport report;
  barcast::make_texture(dir / "in.exr", dir / "out.tx", options, &report);

  const std::vector<std::pair<int, int>> sizes = mip_sizes(96, 40);
  EXPECT_EQ(count_levels(dir / "out.tx"), int(sizes.size()));
  EXPECT_EQ(report.levels, int(sizes.size()));
  EXPECT_FALSE(report.linearized);  // an EXR is linear already
  EXPECT_EQ(report.data_type, "float");
  for (int level = 0; level < int(sizes.size()); ++level) {
    const Level l = read_level(dir / "out.tx", level);
    EXPECT_EQ(l.spec.width, sizes[size_t(level)].first) << "level " << level;
    EXPECT_EQ(l.spec.height, sizes[size_t(level)].second) << "level " << level;
    EXPECT_EQ(l.spec.tile_width, 32);
    EXPECT_EQ(l.spec.tile_height, 32);
  }
  const Level base = read_level(dir / "out.tx", 0);
  EXPECT_EQ(base.spec.get_string_attribute("wrapmodes"), "periodic,clamp");
  EXPECT_EQ(base.spec.format, OIIO::TypeFloat);
  ASSERT_EQ(base.image.pixels.size(), input.pixels.size());
  for (size_t i = 0; i < input.pixels.size(); ++i) ASSERT_EQ(base.image.pixels[i], input.pixels[i]) << "sample " << i;
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"in.exr", "out.tx"}));  // no temporaries left
}

TEST(MakeTexture, BoxLevelsAreTwoByTwoAveragesAndOtherFiltersDiffer) {
  TempDir dir;
  const Image input = gradient(64, 64);
  write_input(dir / "in.exr", input, OIIO::TypeFloat);
  barcast::make_texture(dir / "in.exr", dir / "box.exr", {});
  const Level level1 = read_level(dir / "box.exr", 1);
  ASSERT_EQ(level1.image.width, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      for (int c = 0; c < 3; ++c) {
        const float mean = (input.at(2 * x, 2 * y, c) + input.at(2 * x + 1, 2 * y, c) + input.at(2 * x, 2 * y + 1, c) +
                            input.at(2 * x + 1, 2 * y + 1, c)) / 4;
        ASSERT_NEAR(level1.image.at(x, y, c), mean, 1e-6) << x << "," << y << "," << c;
      }
  barcast::TextureMakeOptions lanczos;
  lanczos.mip_filter = "lanczos3";
  barcast::make_texture(dir / "in.exr", dir / "lanczos.exr", lanczos);
  const Level other = read_level(dir / "lanczos.exr", 1);
  double largest = 0;
  for (size_t i = 0; i < other.image.pixels.size(); ++i)
    largest = std::max(largest, double(std::abs(other.image.pixels[i] - level1.image.pixels[i])));
  EXPECT_GT(largest, 1e-4);  // the filter option reaches make_texture
}

TEST(MakeTexture, OutputDataTypesKeepLevelZeroWithinTheirPrecision) {
  TempDir dir;
  const Image input = gradient(48, 32);
  write_input(dir / "in.exr", input, OIIO::TypeFloat);
  struct Case {
    const char* name;
    const char* file;
    OIIO::TypeDesc type;
    double tolerance;
  };
  for (const Case& c : {Case{"uint8", "u8.tx", OIIO::TypeUInt8, 0.5 / 255 + 1e-6}, Case{"uint16", "u16.tif", OIIO::TypeUInt16, 0.5 / 65535 + 1e-7},
                        Case{"half", "h.exr", OIIO::TypeHalf, 1.0 / 2048}, Case{"float", "f.exr", OIIO::TypeFloat, 0}}) {
    barcast::TextureMakeOptions options;
    options.data_type = c.name;
    barcast::make_texture(dir / "in.exr", dir / c.file, options);
    const Level base = read_level(dir / c.file, 0);
    EXPECT_EQ(base.spec.format, c.type) << c.name;
    for (size_t i = 0; i < input.pixels.size(); ++i)
      ASSERT_NEAR(base.image.pixels[i], input.pixels[i], c.tolerance) << c.name << " sample " << i;
  }
}

TEST(MakeTexture, SrgbInputsAreDecodedToLinearUnlessToldNot) {
  TempDir dir;
  Image ramp{256, 4, 1, {}};
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 256; ++x) ramp.pixels.push_back(float(x) / 255.0f);
  write_input(dir / "ramp.png", ramp, OIIO::TypeUInt8);  // OIIO tags PNG as sRGB

  barcast::TextureMakeReport report;
  barcast::make_texture(dir / "ramp.png", dir / "linear.tx", {}, &report);
  EXPECT_TRUE(report.linearized);
  const Level linear = read_level(dir / "linear.tx", 0);
  EXPECT_EQ(linear.spec.format, OIIO::TypeUInt16);  // 8 bits of linear values would band
  EXPECT_NE(linear.spec.get_string_attribute("oiio:ColorSpace"), "sRGB");
  for (int x = 0; x < 256; ++x)
    ASSERT_NEAR(linear.image.at(x, 1), srgb_to_linear(x / 255.0), 1.0 / 65535 + 2e-5) << "code value " << x;

  barcast::TextureMakeOptions raw;
  raw.linearize = false;
  barcast::make_texture(dir / "ramp.png", dir / "raw.tx", raw, &report);
  EXPECT_FALSE(report.linearized);
  const Level stored = read_level(dir / "raw.tx", 0);
  EXPECT_EQ(stored.spec.format, OIIO::TypeUInt8);
  for (int x = 0; x < 256; ++x) ASSERT_NEAR(stored.image.at(x, 1), ramp.at(x, 1), 1e-6) << "code value " << x;  // the same byte
}

// ---- failures: the message names the file, and nothing is written

/// The failures every texture tool shares, for `run(input, output)` returning error_of its call:
/// a missing input, a file that is no image, an output directory that does not exist. Leaves
/// "notes.png" in `dir`; `good_input` is a readable image there, `ext` the output's extension.
void expect_file_failures_named(const TempDir& dir, const std::string& good_input, const std::string& ext,
                                const std::function<std::string(const std::string&, const std::string&)>& run) {
  std::ofstream(dir / "notes.png") << "not an image\n";
  EXPECT_EQ(run(dir / "missing.png", dir / ("a" + ext)), dir / "missing.png" + ": no such file");
  EXPECT_NE(run(dir / "notes.png", dir / ("b" + ext)).find(dir / "notes.png" + ": cannot read image"), std::string::npos);
  EXPECT_EQ(run(good_input, dir / ("nodir/c" + ext)), dir / ("nodir/c" + ext) + ": directory " + dir / "nodir" + " does not exist");
}

TEST(MakeTexture, BadInputsThrowNamingTheFileAndWriteNothing) {
  TempDir dir;
  write_input(dir / "in.exr", gradient(16, 16), OIIO::TypeFloat);
  const auto make = [&](const std::string& in, const std::string& out, barcast::TextureMakeOptions o = {}) {
    return error_of([&] { barcast::make_texture(in, out, o); });
  };
  expect_file_failures_named(dir, dir / "in.exr", ".tx", [&](const std::string& in, const std::string& out) { return make(in, out); });
  EXPECT_NE(make(dir / "in.exr", dir / "d.png").find(dir / "d.png" + ": unsupported texture extension '.png'"), std::string::npos);
  barcast::TextureMakeOptions o;
  o.data_type = "half";
  EXPECT_NE(make(dir / "in.exr", dir / "e.tx", o).find(dir / "e.tx" + ": data type half needs an .exr output"), std::string::npos);
  o = {}, o.wrap = "repeat";
  EXPECT_NE(make(dir / "in.exr", dir / "f.tx", o).find("wrap mode \"repeat\""), std::string::npos);
  o = {}, o.mip_filter = "blurry";
  EXPECT_NE(make(dir / "in.exr", dir / "g.tx", o).find("MIP filter \"blurry\": unknown"), std::string::npos);
  o = {}, o.tile_size = 40;
  EXPECT_NE(make(dir / "in.exr", dir / "h.tx", o).find("tile size 40"), std::string::npos);
  o = {}, o.data_type = "int32";
  EXPECT_NE(make(dir / "in.exr", dir / "i.exr", o).find("data type \"int32\""), std::string::npos);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"in.exr", "notes.png"}));
}

// ---- contour textures

/// A binary disc: a pixel is inside when its centre is within `radius` of (cx, cy).
struct Disc {
  double cx, cy, radius;
  double distance(double x, double y) const { return radius - std::hypot(x - cx, y - cy); }  // positive inside
  Image image(int width, int height) const {
    Image image{width, height, 1, {}};
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) image.pixels.push_back(distance(x + 0.5, y + 0.5) >= 0 ? 1.0f : 0.0f);
    return image;
  }
};

TEST(ContourTexture, DiscDistanceMatchesTheCircleCoverageTheInputAndMetadataIsThere) {
  TempDir dir;
  const Disc disc{128.3, 127.6, 60.35};
  const Image input = disc.image(256, 256);
  write_input(dir / "disc.png", input, OIIO::TypeUInt8);
  barcast::ContourOptions options;  // spread 8
  barcast::ContourReport report;
  barcast::make_contour_texture(dir / "disc.png", dir / "disc.exr", options, &report);

  EXPECT_EQ(report.channel, "luminance");
  EXPECT_EQ(count_levels(dir / "disc.exr"), int(mip_sizes(256, 256).size()));
  const Level base = read_level(dir / "disc.exr", 0);
  ASSERT_EQ(base.spec.nchannels, 2);
  EXPECT_EQ(base.spec.channelnames, (std::vector<std::string>{"coverage", "distance"}));
  EXPECT_EQ(base.spec.format, OIIO::TypeFloat);
  EXPECT_EQ(base.spec.tile_width, 64);
  EXPECT_EQ(base.spec.get_int_attribute("barcast:contour"), 1);
  EXPECT_EQ(base.spec.get_float_attribute("barcast:spread"), 8.0f);
  EXPECT_EQ(base.spec.get_string_attribute("barcast:source"), dir / "disc.png");
  EXPECT_EQ(base.spec.get_string_attribute("wrapmodes"), "clamp,clamp");

  double worst = 0;
  int band = 0;
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x) {
      const float coverage = base.image.at(x, y, 0), distance = base.image.at(x, y, 1);
      ASSERT_EQ(coverage, input.at(x, y)) << x << "," << y;
      ASSERT_EQ(distance > 0, input.at(x, y) == 1.0f) << "sign at " << x << "," << y;
      ASSERT_LE(std::abs(distance), 8.0f);
      const double exact = disc.distance(x + 0.5, y + 0.5);
      if (std::abs(exact) < 7) {
        worst = std::max(worst, std::abs(distance - exact));
        ++band;
      } else if (std::abs(exact) > 9) {
        ASSERT_EQ(std::abs(distance), 8.0f) << "clamped at " << x << "," << y;
      }
    }
  EXPECT_GT(band, 5000);
  EXPECT_LT(worst, 0.75) << "largest error against the circle over the band";
  std::cout << "disc: largest distance error " << worst << " texel over " << band << " band pixels\n";
}

TEST(ContourTexture, DownsampledDiscIsBoxAveragedAndScaledToOutputTexels) {
  TempDir dir;
  const Disc disc{100.4, 99.7, 50.2};
  const Image input = disc.image(200, 200);
  write_input(dir / "disc.png", input, OIIO::TypeUInt8);
  barcast::ContourOptions options;
  options.resolution = 100;
  options.spread = 4;
  barcast::make_contour_texture(dir / "disc.png", dir / "half.exr", options);
  const Level base = read_level(dir / "half.exr", 0);
  ASSERT_EQ(base.spec.width, 100);
  ASSERT_EQ(base.spec.height, 100);
  EXPECT_EQ(base.spec.get_float_attribute("barcast:spread"), 4.0f);
  double worst = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) {
      const float mean = (input.at(2 * x, 2 * y) + input.at(2 * x + 1, 2 * y) + input.at(2 * x, 2 * y + 1) + input.at(2 * x + 1, 2 * y + 1)) / 4;
      ASSERT_NEAR(base.image.at(x, y, 0), mean, 1e-6) << x << "," << y;
      const double exact = disc.distance(2 * x + 1.0, 2 * y + 1.0) / 2;  // in output texels
      if (std::abs(exact) < 3) worst = std::max(worst, std::abs(base.image.at(x, y, 1) - exact));
      if (std::abs(exact) > 1) {
        ASSERT_EQ(base.image.at(x, y, 1) > 0, exact > 0) << "sign at " << x << "," << y;
      }
    }
  EXPECT_LT(worst, 0.75);
}

TEST(ContourTexture, SquareEdgesLieOnPixelBoundaries) {
  // Inside: x in [20, 40), y in [10, 30) of a 64x48 mask.
  const int width = 64, height = 48;
  std::vector<std::uint8_t> mask(size_t(width * height), 0);
  Image image{width, height, 1, {}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const bool inside = x >= 20 && x < 40 && y >= 10 && y < 30;
      mask[size_t(y * width + x)] = inside;
      image.pixels.push_back(inside ? 1.0f : 0.0f);
    }
  const std::vector<float> sd = barcast::signed_distance_to_contour(mask, width, height);
  const auto at = [&](int x, int y) { return sd[size_t(y * width + x)]; };
  for (int y = 11; y < 29; ++y) {  // left and right edges, away from the corners
    EXPECT_EQ(at(20, y), 0.5f);
    EXPECT_EQ(at(19, y), -0.5f);
    EXPECT_EQ(at(21, y), 1.5f);
    EXPECT_EQ(at(17, y), -2.5f);
    EXPECT_EQ(at(39, y), 0.5f);
    EXPECT_EQ(at(40, y), -0.5f);
  }
  for (int x = 21; x < 39; ++x) {  // top and bottom edges
    EXPECT_EQ(at(x, 10), 0.5f);
    EXPECT_EQ(at(x, 9), -0.5f);
    EXPECT_EQ(at(x, 29), 0.5f);
    EXPECT_EQ(at(x, 30), -0.5f);
  }
  EXPECT_FLOAT_EQ(at(18, 8), -(std::sqrt(8.0f) - 0.5f));  // diagonal from the corner pixel (20, 10)
  EXPECT_EQ(at(30, 20), 9.5f);  // the centre: 10 pixels from the nearest outside centre

  // The same values through the file (the input is the mask, inverted twice).
  TempDir dir;
  for (float& v : image.pixels) v = 1 - v;
  write_input(dir / "square.png", image, OIIO::TypeUInt8);
  barcast::ContourOptions options;
  options.invert = true;
  options.spread = 16;
  barcast::make_contour_texture(dir / "square.png", dir / "square.exr", options);
  const Level base = read_level(dir / "square.exr", 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      ASSERT_EQ(base.image.at(x, y, 1), std::clamp(at(x, y), -16.0f, 16.0f)) << x << "," << y;
      ASSERT_EQ(base.image.at(x, y, 0), float(mask[size_t(y * width + x)])) << x << "," << y;
    }
}

TEST(ContourTexture, AllInsideOrAllOutsideClampToTheSpread) {
  TempDir dir;
  for (std::uint8_t fill : {0, 1}) {
    const std::vector<float> sd = barcast::signed_distance_to_contour(std::vector<std::uint8_t>(12, fill), 4, 3);
    for (float d : sd) EXPECT_EQ(d, fill ? INFINITY : -INFINITY);  // no contour anywhere
    // A 4x3 image is narrower than the spread: the file still holds +-spread, not a size.
    write_input(dir / "flat.png", Image{4, 3, 1, std::vector<float>(12, float(fill))}, OIIO::TypeUInt8);
    barcast::make_contour_texture(dir / "flat.png", dir / "flat.exr", {});
    const Image flat = read_level(dir / "flat.exr", 0).image;
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x) {
        EXPECT_EQ(flat.at(x, y, 0), float(fill));
        EXPECT_EQ(flat.at(x, y, 1), fill ? 8.0f : -8.0f);
      }
  }
}

TEST(ContourTexture, ChannelChoiceThresholdAndInvert) {
  TempDir dir;
  // RGBA: alpha is a left half, red a top half, green nothing.
  Image rgba{32, 16, 4, {}};
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 32; ++x) rgba.pixels.insert(rgba.pixels.end(), {y < 8 ? 0.9f : 0.1f, 0.0f, 0.0f, x < 16 ? 1.0f : 0.0f});
  write_input(dir / "rgba.exr", rgba, OIIO::TypeFloat);
  const auto coverage_of = [&](barcast::ContourOptions o, std::string* channel = nullptr) {
    barcast::ContourReport report;
    barcast::make_contour_texture(dir / "rgba.exr", dir / "out.exr", o, &report);
    if (channel) *channel = report.channel;
    return read_level(dir / "out.exr", 0).image;
  };
  std::string channel;
  Image auto_choice = coverage_of({}, &channel);
  EXPECT_EQ(channel, "A");
  EXPECT_EQ(auto_choice.at(3, 12, 0), 1.0f);
  EXPECT_EQ(auto_choice.at(20, 2, 0), 0.0f);
  barcast::ContourOptions red;
  red.channel = "R";
  Image by_red = coverage_of(red, &channel);
  EXPECT_EQ(channel, "R");
  EXPECT_EQ(by_red.at(20, 2, 0), 1.0f);
  EXPECT_EQ(by_red.at(3, 12, 0), 0.0f);
  red.threshold = 0.95;  // red never reaches it: nothing inside
  EXPECT_EQ(coverage_of(red).at(20, 2, 0), 0.0f);
  barcast::ContourOptions inverted;
  inverted.invert = true;
  Image flipped = coverage_of(inverted);
  EXPECT_EQ(flipped.at(3, 12, 0), 0.0f);
  EXPECT_EQ(flipped.at(20, 2, 0), 1.0f);
  EXPECT_GT(flipped.at(20, 2, 1), 0.0f);
  barcast::ContourOptions luminance;
  luminance.channel = "luminance";  // 0.2126 * 0.9 < 0.5: nothing inside
  EXPECT_EQ(coverage_of(luminance, &channel).at(20, 2, 0), 0.0f);
  EXPECT_EQ(channel, "luminance");
}

TEST(ContourTexture, BadInputsThrowNamingTheFileAndWriteNothing) {
  TempDir dir;
  write_input(dir / "in.png", Disc{8, 8, 4}.image(16, 16), OIIO::TypeUInt8);
  const auto contour = [&](const std::string& in, const std::string& out, barcast::ContourOptions o = {}) {
    return error_of([&] { barcast::make_contour_texture(in, out, o); });
  };
  expect_file_failures_named(dir, dir / "in.png", ".exr", [&](const std::string& in, const std::string& out) { return contour(in, out); });
  EXPECT_NE(contour(dir / "in.png", dir / "d.tx").find(dir / "d.tx" + ": a contour texture is written as .exr"), std::string::npos);
  barcast::ContourOptions o;
  o.resolution = 32;
  EXPECT_NE(contour(dir / "in.png", dir / "e.exr", o).find(dir / "in.png" + ": resolution 32 is larger than the image (16x16)"),
            std::string::npos);
  o = {}, o.channel = "Q";
  EXPECT_NE(contour(dir / "in.png", dir / "f.exr", o).find(dir / "in.png" + ": no channel \"Q\" (it has Y"), std::string::npos);
  o = {}, o.spread = 0;
  EXPECT_NE(contour(dir / "in.png", dir / "g.exr", o).find("spread"), std::string::npos);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"in.png", "notes.png"}));
}

// ---- contour_alpha: the renderer's rule

TEST(ContourAlpha, MagnifiedIsASharpEdgeAtTheZeroCrossing) {
  const double pixel = 0.01;  // a hundred pixels per texel
  for (double coverage : {0.0, 0.3, 1.0}) {
    EXPECT_EQ(barcast::contour_alpha(coverage, 0.006, pixel), 1.0);
    EXPECT_EQ(barcast::contour_alpha(coverage, -0.006, pixel), 0.0);
    EXPECT_EQ(barcast::contour_alpha(coverage, 3.0, pixel), 1.0);
    EXPECT_EQ(barcast::contour_alpha(coverage, -3.0, pixel), 0.0);
    EXPECT_DOUBLE_EQ(barcast::contour_alpha(coverage, 0.0, pixel), 0.5);
  }
  // One pixel wide ramp: monotonic, and symmetric about the crossing.
  double previous = -1;
  for (double d = -0.6; d <= 0.6; d += 0.01) {
    const double a = barcast::contour_alpha(0.5, d, 1.0);
    EXPECT_GE(a, previous);
    EXPECT_NEAR(a + barcast::contour_alpha(0.5, -d, 1.0), 1.0, 1e-12);
    previous = a;
  }
  EXPECT_EQ(barcast::contour_alpha(0.5, 0.5, 1.0), 1.0);
  EXPECT_EQ(barcast::contour_alpha(0.5, -0.5, 1.0), 0.0);
  // A zero-width pixel is a step, not a division by zero.
  EXPECT_EQ(barcast::contour_alpha(0.5, 1e-3, 0.0), 1.0);
  EXPECT_EQ(barcast::contour_alpha(0.5, -1e-3, 0.0), 0.0);
}

TEST(ContourAlpha, MinifiedIsCoverageAndBlendsBetweenOneAndTwoTexels) {
  for (double coverage : {0.0, 0.25, 0.8, 1.0})
    for (double distance : {-5.0, -0.2, 0.0, 0.4, 6.0})
      for (double pixel : {2.0, 3.5, 100.0}) EXPECT_EQ(barcast::contour_alpha(coverage, distance, pixel), coverage);
  // Halfway between one and two texels: the mean of the sharp rule and coverage.
  const double w = 1.5, s = std::clamp((0.3 + w / 2) / w, 0.0, 1.0), smooth = s * s * (3 - 2 * s);
  EXPECT_NEAR(barcast::contour_alpha(0.2, 0.3, 1.5), 0.5 * smooth + 0.5 * 0.2, 1e-12);
}

TEST(ContourAlpha, TextureSystemLookupsOfADiscDrawItsEdge) {
  // The renderer's path: OIIO's TextureSystem filters the two channels, contour_alpha decides.
  TempDir dir;
  const Disc disc{64.2, 63.8, 30.3};
  write_input(dir / "disc.png", disc.image(128, 128), OIIO::TypeUInt8);
  barcast::make_contour_texture(dir / "disc.png", dir / "disc.exr", {});
  OIIO::TextureSystem* ts = OIIO::TextureSystem::create(false);
  OIIO::TextureOpt opt;
  const OIIO::ustring file(dir / "disc.exr");
  const float t = float(disc.cy / 128), magnified = 0.05f / 128;  // 20 pixels per texel
  double previous_alpha = 1, crossing = -1;
  for (double x = disc.cx; x < 128; x += 0.01) {
    float result[2];
    ASSERT_TRUE(ts->texture(file, opt, float(x / 128), t, magnified, 0, 0, magnified, 2, result)) << ts->geterror();
    const double alpha = barcast::contour_alpha(result[0], result[1], 0.05);
    if (previous_alpha >= 0.5 && alpha < 0.5 && crossing < 0) crossing = x;
    if (x < disc.cx + disc.radius - 2) {
      ASSERT_EQ(alpha, 1.0) << "at " << x;
    }
    if (x > disc.cx + disc.radius + 2) {
      ASSERT_EQ(alpha, 0.0) << "at " << x;
    }
    previous_alpha = alpha;
  }
  EXPECT_NEAR(crossing, disc.cx + disc.radius, 0.75);
  // Minified (4 texels per pixel), alpha is the filtered coverage: about the disc's area fraction.
  float mean = 0;
  for (int j = 0; j < 32; ++j)
    for (int i = 0; i < 32; ++i) {
      float result[2];
      ts->texture(file, opt, (i + 0.5f) / 32, (j + 0.5f) / 32, 1.0f / 32, 0, 0, 1.0f / 32, 2, result);
      mean += float(barcast::contour_alpha(result[0], result[1], 4.0)) / 1024;
    }
  EXPECT_NEAR(mean, M_PI * disc.radius * disc.radius / (128.0 * 128.0), 0.01);
  OIIO::TextureSystem::destroy(ts);
}

}  // namespace
