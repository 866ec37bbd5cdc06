#include "contour_texture.h"

#include <cmath>
#include <limits>

#include "error.h"
#include "texture_internal.h"

namespace barcast {

namespace {

using namespace texture_detail;

/// Felzenszwalb and Huttenlocher's 1D squared distance transform of the sampled function f
/// (stride `stride`, n samples): out[p] = min over q of (p - q)^2 + f[q], in linear time, via the
/// lower envelope of the parabolas rooted at each q. `v` (n) and `z` (n + 1) are scratch space.
void squared_distance_1d(double* data, int n, std::ptrdiff_t stride, std::vector<double>& f, std::vector<int>& v,
                         std::vector<double>& z) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int q = 0; q < n; ++q) f[size_t(q)] = data[q * stride];
  // Where the parabola rooted at q rises above the one rooted at p (p < q).
  auto intersection = [&](int q, int p) {
    return ((f[size_t(q)] + double(q) * q) - (f[size_t(p)] + double(p) * p)) / (2.0 * (q - p));
  };
  int k = 0;
  v[0] = 0, z[0] = -kInf, z[1] = kInf;
  for (int q = 1; q < n; ++q) {
    double s = intersection(q, v[size_t(k)]);
    while (s <= z[size_t(k)]) s = intersection(q, v[size_t(--k)]);
    ++k;
    v[size_t(k)] = q, z[size_t(k)] = s, z[size_t(k) + 1] = kInf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[size_t(k) + 1] < q) ++k;
    const double d = q - v[size_t(k)];
    data[q * stride] = d * d + f[size_t(v[size_t(k)])];
  }
}

/// A large finite "no feature here": it keeps the envelope arithmetic free of inf - inf, and stays
/// far above any real squared distance (below 2^31 for 2^15-pixel sides).
constexpr double kNoFeature = 1e20;

/// Squared distance from each pixel centre to the nearest pixel with mask == `feature`, or at
/// least kNoFeature where there is none. Doubles hold every squared distance exactly.
std::vector<double> squared_distance_to(const std::vector<std::uint8_t>& mask, bool feature, int width, int height) {
  std::vector<double> d(mask.size());
  for (size_t i = 0; i < mask.size(); ++i) d[i] = (mask[i] != 0) == feature ? 0.0 : kNoFeature;
  const size_t longest = size_t(std::max(width, height));
  std::vector<double> f(longest), z(longest + 1);
  std::vector<int> v(longest);
  for (int x = 0; x < width; ++x) squared_distance_1d(d.data() + x, height, width, f, v, z);
  for (int y = 0; y < height; ++y) squared_distance_1d(d.data() + size_t(y) * size_t(width), width, 1, f, v, z);
  return d;
}

/// The one-channel image that decides inside, and its name for the report.
OIIO::ImageBuf deciding_channel(const OIIO::ImageBuf& image, const std::string& input, const std::string& choice,
                                std::string& name) {
  const OIIO::ImageSpec& spec = image.spec();
  int index = -1;
  if (choice == "auto" && spec.alpha_channel >= 0) index = spec.alpha_channel;
  else if (choice != "auto" && choice != "luminance") {
    index = spec.channelindex(choice);
    if (index < 0) {
      std::string names;
      for (const std::string& c : spec.channelnames) names += (names.empty() ? "" : ", ") + c;
      throw Error(input + ": no channel \"" + choice + "\" (it has " + names + "; or use auto or luminance)");
    }
  }
  OIIO::ImageBuf one;
  if (index >= 0) {
    name = spec.channelnames[size_t(index)];
    one = OIIO::ImageBufAlgo::channels(image, 1, {index});
  } else {
    name = "luminance";
    // Rec.709 luma weights of the first three channels; a grey image is its first channel.
    std::vector<float> weights(size_t(spec.nchannels), 0.0f);
    if (spec.nchannels >= 3) weights[0] = 0.2126f, weights[1] = 0.7152f, weights[2] = 0.0722f;
    else weights[0] = 1.0f;
    one = OIIO::ImageBufAlgo::channel_sum(image, weights);
  }
  if (one.has_error()) throw Error(input + ": cannot extract the " + name + " channel: " + one.geterror());
  return one;
}

}  // namespace

std::vector<float> signed_distance_to_contour(const std::vector<std::uint8_t>& inside, int width, int height) {
  if (width <= 0 || height <= 0 || inside.size() != size_t(width) * size_t(height))
    throw Error("signed_distance_to_contour: a " + std::to_string(width) + "x" + std::to_string(height) + " mask needs " +
                std::to_string(std::max(0, width) * std::max(0, height)) + " values, got " + std::to_string(inside.size()));
  const std::vector<double> to_outside = squared_distance_to(inside, false, width, height);
  const std::vector<double> to_inside = squared_distance_to(inside, true, width, height);
  constexpr float kNoContour = std::numeric_limits<float>::infinity();
  std::vector<float> sd(inside.size());
  for (size_t i = 0; i < inside.size(); ++i) {
    // The nearest centre of the other kind is at least one pixel away; the boundary lies half a
    // pixel before it along a row or column, which is where the zero crossing is put.
    const double squared = inside[i] ? to_outside[i] : to_inside[i];
    const float distance = squared >= kNoFeature ? kNoContour : float(std::sqrt(squared) - 0.5);
    sd[i] = inside[i] ? distance : -distance;
  }
  return sd;
}

void make_contour_texture(const std::string& input, const std::string& output, const ContourOptions& options,
                          ContourReport* report) {
  // Everything that can be refused without the input is, before it is read.
  if (!check_texture_output(output))
    throw Error(output + ": a contour texture is written as .exr (TIFF textures cannot hold its barcast: metadata)");
  if (!std::isfinite(options.threshold)) throw Error("threshold: expected a finite number");
  if (!(options.spread > 0) || !std::isfinite(options.spread)) throw Error("spread: expected a positive number of texels");
  if (options.resolution < 0) throw Error("resolution: expected a positive number of texels (or 0: the input's size)");
  OIIO::ImageSpec config;
  config.attribute("wrapmodes", wrap_modes(options.wrap));
  check_tile_size(options.tile_size);

  const OIIO::ImageBuf image = read_image(input, OIIO::TypeFloat);
  const int width = image.spec().width, height = image.spec().height;
  const int longest = std::max(width, height);
  const int resolution = options.resolution ? options.resolution : longest;
  if (resolution > longest)
    throw Error(input + ": resolution " + std::to_string(resolution) + " is larger than the image (" + std::to_string(width) +
                "x" + std::to_string(height) + "); a binary image has no detail to upsample");

  std::string channel_name;
  const OIIO::ImageBuf decider = deciding_channel(image, input, options.channel, channel_name);
  std::vector<float> values(size_t(width) * size_t(height));
  decider.get_pixels(decider.roi(), OIIO::TypeFloat, values.data());
  std::vector<std::uint8_t> inside(values.size());
  std::size_t inside_pixels = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    inside[i] = (values[i] >= options.threshold) != options.invert;
    inside_pixels += inside[i];
  }
  const std::vector<float> distance = signed_distance_to_contour(inside, width, height);

  // Output texels per input pixel. Input distances are clamped a little beyond the spread first,
  // so a box average near the clamp still sees true distances: an output texel's box reaches at
  // most one output texel from its centre.
  const double scale = double(resolution) / double(longest);
  const float far = float((options.spread + 2) / scale);
  OIIO::ImageSpec spec(width, height, 2, OIIO::TypeFloat);
  spec.channelnames = {"coverage", "distance"};
  std::vector<float> pixels(values.size() * 2);
  for (size_t i = 0; i < values.size(); ++i) {
    pixels[2 * i] = inside[i] ? 1.0f : 0.0f;
    pixels[2 * i + 1] = std::clamp(distance[i], -far, far);
  }
  OIIO::ImageBuf contour(spec);
  contour.set_pixels(contour.roi(), OIIO::TypeFloat, pixels.data());

  if (resolution < longest) {
    // Area averages (a box one output texel wide): coverage becomes the fraction inside, and the
    // average of a distance field that is linear across the box is its value at the centre.
    const int out_width = std::max(1, int(std::lround(width * scale))), out_height = std::max(1, int(std::lround(height * scale)));
    OIIO::ImageBuf resized;
    if (!OIIO::ImageBufAlgo::resize(resized, contour, "box", 1.0f, OIIO::ROI(0, out_width, 0, out_height, 0, 1, 0, 2)))
      throw Error(input + ": cannot downsample to " + std::to_string(out_width) + "x" + std::to_string(out_height) + ": " +
                  resized.geterror());
    contour = std::move(resized);
  }
  const float spread = float(options.spread);
  const float factors[] = {1.0f, float(scale)}, low[] = {0.0f, -spread}, high[] = {1.0f, spread};
  if (!OIIO::ImageBufAlgo::mul(contour, contour, OIIO::cspan<float>(factors)) ||
      !OIIO::ImageBufAlgo::clamp(contour, contour, low, high))
    throw Error(input + ": cannot scale the distance: " + contour.geterror());
  contour.specmod().channelnames = {"coverage", "distance"};

  config.format = OIIO::TypeFloat;
  config.tile_width = config.tile_height = options.tile_size;
  config.tile_depth = 1;
  // Box MIP levels keep coverage an area fraction and distances in base-level texels.
  config.attribute("maketx:filtername", "box");
  config.attribute("barcast:contour", 1);
  config.attribute("barcast:spread", spread);
  config.attribute("barcast:source", input);
  const WrittenTexture written = write_mipmapped(contour, output, config);
  if (report) {
    report->source_width = width, report->source_height = height;
    report->width = written.base.width, report->height = written.base.height;
    report->levels = written.levels;
    report->channel = channel_name;
    report->inside_pixels = inside_pixels;
  }
}

}  // namespace barcast
