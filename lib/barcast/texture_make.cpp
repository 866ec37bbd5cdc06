#include "texture_make.h"

#include <OpenImageIO/filter.h>
#include <OpenImageIO/imageio.h>
#include <OpenImageIO/strutil.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <sstream>
#include <system_error>
#include <vector>

#include "atomic_file.h"
#include "error.h"
#include "file_name.h"
#include "texture_internal.h"

namespace barcast {

namespace texture_detail {

std::string wrap_modes(const std::string& wrap) {
  static const char* kModes[] = {"black", "clamp", "periodic", "mirror"};
  std::vector<std::string> parts = OIIO::Strutil::splits(wrap, ",");
  if (parts.size() == 1) parts.push_back(parts[0]);
  bool known = parts.size() == 2;
  for (const std::string& p : parts)
    known &= std::find(std::begin(kModes), std::end(kModes), p) != std::end(kModes);
  if (!known) throw Error("wrap mode \"" + wrap + "\": expected black, clamp, periodic or mirror, or S,T (e.g. periodic,clamp)");
  return parts[0] + "," + parts[1];
}

void check_tile_size(int tile) {
  if (tile < 16 || tile > 1024 || tile % 16 != 0)
    throw Error("tile size " + std::to_string(tile) + ": expected a multiple of 16 from 16 to 1024");
}

bool check_texture_output(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext != ".exr" && ext != ".tx" && ext != ".tif" && ext != ".tiff")
    throw Error(path + ": unsupported texture extension '" + ext + "' (supported: .tx, .tif, .tiff, .exr)");
  check_output_directory(path);
  return ext == ".exr";
}

OIIO::ImageBuf read_image(const std::string& path, OIIO::TypeDesc type) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw Error(path + ": is a directory, not an image");
  OIIO::ImageBuf image(path);
  if (!image.read(0, 0, true, type)) throw Error(path + ": cannot read image: " + image.geterror());
  return image;
}

WrittenTexture write_mipmapped(const OIIO::ImageBuf& image, const std::string& output, const OIIO::ImageSpec& config) {
  // make_texture writes its own temporary next to the name it is given and renames it over that
  // name, removing it on failure; handing it our hidden temporary keeps both out of sight and
  // leaves the final name untouched until the whole pyramid is on disk.
  AtomicFile file(output);
  std::ostringstream log;
  if (!OIIO::ImageBufAlgo::make_texture(OIIO::ImageBufAlgo::MakeTxTexture, image, file.temporary().string(), config, &log)) {
    std::string why = OIIO::geterror();
    if (why.empty()) why = log.str();
    throw Error(output + ": cannot make the texture: " + why);
  }
  WrittenTexture written;
  if (std::unique_ptr<OIIO::ImageInput> in = OIIO::ImageInput::open(file.temporary().string())) {
    written.base = in->spec();
    while (in->seek_subimage(0, written.levels)) ++written.levels;
  }
  if (written.levels == 0) throw Error(output + ": the texture written cannot be read back: " + OIIO::geterror());
  file.commit(output);
  return written;
}

}  // namespace texture_detail

namespace {

using namespace texture_detail;

OIIO::TypeDesc parse_data_type(const std::string& name, bool exr, const std::string& output) {
  if (name == "uint8") return OIIO::TypeUInt8;
  if (name == "uint16") return OIIO::TypeUInt16;
  if (name == "float") return OIIO::TypeFloat;
  if (name == "half") {
    // OIIO 2.4's TIFF writer silently stores half as 32-bit float.
    if (!exr) throw Error(output + ": data type half needs an .exr output (TIFF textures store it as float)");
    return OIIO::TypeHalf;
  }
  throw Error("data type \"" + name + "\": expected uint8, uint16, half or float");
}

void check_mip_filter(const std::string& name) {
  std::string known;
  for (int i = 0; i < OIIO::Filter2D::num_filters(); ++i) {
    const OIIO::FilterDesc& desc = OIIO::Filter2D::get_filterdesc(i);
    if (name == desc.name) return;
    known += (known.empty() ? "" : ", ") + std::string(desc.name);
  }
  throw Error("MIP filter \"" + name + "\": unknown (OpenImageIO has " + known + ")");
}

}  // namespace

void make_texture(const std::string& input, const std::string& output, const TextureMakeOptions& options,
                  TextureMakeReport* report) {
  // Everything that can be refused without the input is, before it is read.
  const bool exr = check_texture_output(output);
  OIIO::ImageSpec config;
  config.attribute("wrapmodes", wrap_modes(options.wrap));
  check_mip_filter(options.mip_filter);
  config.attribute("maketx:filtername", options.mip_filter);
  check_tile_size(options.tile_size);
  config.tile_width = config.tile_height = options.tile_size;
  config.tile_depth = 1;
  OIIO::TypeDesc data_type = options.data_type.empty() ? OIIO::TypeUnknown : parse_data_type(options.data_type, exr, output);

  OIIO::ImageBuf image = read_image(input);
  const bool linearize = options.linearize && OIIO::Strutil::iequals(image.spec().get_string_attribute("oiio:ColorSpace"), "sRGB");
  if (linearize) {
    // Decoded here rather than through make_texture's maketx:incolorspace, which in OIIO 2.4 insists
    // on an OCIO config file; colorconvert falls back to OIIO's own sRGB curve when $OCIO is unset
    // (and uses the $OCIO config's "sRGB" if it defines one). Into floats, so no precision is lost
    // before the output type is chosen. Readers hand OIIO premultiplied colour: the colour itself
    // is decoded, not colour times alpha.
    OIIO::ImageSpec float_spec = image.spec();
    float_spec.set_format(OIIO::TypeFloat);
    OIIO::ImageBuf linear(float_spec);
    if (!OIIO::ImageBufAlgo::colorconvert(linear, image, "sRGB", "linear", image.spec().alpha_channel >= 0))
      throw Error(input + ": cannot decode sRGB to linear: " + linear.geterror());
    // The file is labelled as what it now holds (make_texture copies the input's metadata).
    linear.specmod().attribute("oiio:ColorSpace", "linear");
    linear.specmod().erase_attribute("Exif:ColorSpace");
    if (data_type == OIIO::TypeUnknown)
      data_type = image.nativespec().format.size() == 1 ? (exr ? OIIO::TypeHalf : OIIO::TypeUInt16) : image.nativespec().format;
    image = std::move(linear);
  }
  config.format = data_type;  // TypeUnknown: make_texture keeps the input's

  const WrittenTexture written = write_mipmapped(image, output, config);
  if (report) {
    report->width = written.base.width;
    report->height = written.base.height;
    report->levels = written.levels;
    report->data_type = written.base.format.c_str();
    report->linearized = linearize;
  }
}

}  // namespace barcast
