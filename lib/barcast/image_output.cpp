#include "image_output.h"


#include <OpenColorIO/OpenColorIO.h>
#include <glm/matrix.hpp>
#include <OpenImageIO/imageio.h>

#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <mutex>
#include <system_error>
#include <vector>

#include "atomic_file.h"
#include "error.h"
#include "file_name.h"

namespace OCIO = OCIO_NAMESPACE;
namespace fs = std::filesystem;

namespace barcast {
namespace {

constexpr const char* kSupportedExtensions = ".exr, .png, .tif, .tiff, .jpg, .jpeg";

/// An output format barcast can write: which OIIO plugin, and for display-referred formats the
/// integer type pixels are quantised to (TypeUnknown marks the scene-linear AOV format).
struct Format {
  const char* oiio_plugin;
  OIIO::TypeDesc display_type;
};

Format format_for(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".exr") return {"openexr", OIIO::TypeUnknown};
  if (ext == ".png") return {"png", OIIO::TypeUInt8};
  if (ext == ".jpg" || ext == ".jpeg") return {"jpeg", OIIO::TypeUInt8};
  if (ext == ".tif" || ext == ".tiff") return {"tiff", OIIO::TypeUInt16};
  throw Error(path + ": unsupported image extension '" + ext + "' (supported: " + kSupportedExtensions + ")");
}

/// One AOV: its FrameBuffer member and the EXR channel it is written to, in file order.
struct Aov {
  AovChannel<float> FrameBuffer::*data;
  const char* field;     // member name, for error messages about malformed frames
  const char* exr_name;  // EXR convention: unlayered R,G,B,A,Z; vectors as layer.x/y/z
};
constexpr Aov kAovs[] = {
    {&FrameBuffer::r, "r", "R"},       {&FrameBuffer::g, "g", "G"},       {&FrameBuffer::b, "b", "B"},
    {&FrameBuffer::a, "a", "A"},       {&FrameBuffer::z, "z", "Z"},       {&FrameBuffer::nx, "nx", "N.x"},
    {&FrameBuffer::ny, "ny", "N.y"},   {&FrameBuffer::nz, "nz", "N.z"},   {&FrameBuffer::px, "px", "P.x"},
    {&FrameBuffer::py, "py", "P.y"},   {&FrameBuffer::pz, "pz", "P.z"},   {&FrameBuffer::id, "id", "id"}};
constexpr int kAlphaChannel = 3, kDepthChannel = 4;

/// Rejects frames whose channels disagree with width x height (writing them would read out of
/// bounds or silently drop data); a channel may also be empty: not rendered.
void check_frame(const FrameBuffer& fb, const std::string& path) {
  if (fb.width <= 0 || fb.height <= 0)
    throw Error(path + ": cannot write an empty " + std::to_string(fb.width) + "x" + std::to_string(fb.height) +
                " frame");
  const size_t n = size_t(fb.width) * size_t(fb.height);
  bool any = false;
  for (const Aov& aov : kAovs) {
    size_t size = (fb.*aov.data).size();
    if (size != n && size != 0)
      throw Error(path + ": frame channel '" + aov.field + "' has " + std::to_string(size) + " values, expected " +
                  std::to_string(n));
    any |= size == n;
  }
  if (!any) throw Error(path + ": the frame has no channels to write");
}

/// The AOVs of kAovs that the frame holds, in file order.
std::vector<const Aov*> present_aovs(const FrameBuffer& fb) {
  std::vector<const Aov*> out;
  for (const Aov& aov : kAovs)
    if (!(fb.*aov.data).empty()) out.push_back(&aov);
  return out;
}

/// The float EXR header: the AOVs present, alpha and depth flagged, ZIP compressed (lossless, and
/// the usual choice for renders because it compresses noisy float data well at low cost).
OIIO::ImageSpec exr_spec(const FrameBuffer& fb, const ImageWriteOptions& opt) {
  std::vector<const Aov*> aovs = present_aovs(fb);
  OIIO::ImageSpec spec(fb.width, fb.height, int(aovs.size()), OIIO::TypeFloat);
  spec.channelnames.clear();
  spec.alpha_channel = spec.z_channel = -1;
  for (const Aov* aov : aovs) {
    if (aov == &kAovs[kAlphaChannel]) spec.alpha_channel = int(spec.channelnames.size());
    if (aov == &kAovs[kDepthChannel]) spec.z_channel = int(spec.channelnames.size());
    spec.channelnames.emplace_back(aov->exr_name);
  }
  spec.attribute("compression", "zip");
  if (opt.has_camera) {
    // OIIO's names for OpenEXR's worldToCamera and worldToNDC.
    spec.attribute("worldtocamera", OIIO::TypeMatrix, opt.world_to_camera);
    spec.attribute("worldtoscreen", OIIO::TypeMatrix, opt.world_to_ndc);
  }
  return spec;
}

/// Pixel-interleaved copy of the AOVs present, in kAovs order, the layout OIIO writes from.
std::vector<float> interleave_aovs(const FrameBuffer& fb) {
  std::vector<const Aov*> aovs = present_aovs(fb);
  const size_t nc = aovs.size();
  const size_t n = size_t(fb.width) * size_t(fb.height);
  std::vector<float> pixels(n * nc);
  for (size_t c = 0; c < nc; ++c) {
    const AovChannel<float>& channel = fb.*aovs[c]->data;
    for (size_t i = 0; i < n; ++i) pixels[i * nc + c] = channel[i];
  }
  return pixels;
}

/// Where the OCIO config comes from, so load errors can say why that file was chosen.
struct ConfigChoice {
  std::string path;
  std::string origin;
};

ConfigChoice choose_ocio_config(const ImageWriteOptions& opt) {
  if (!opt.ocio_config.empty()) return {opt.ocio_config, "set in ImageWriteOptions::ocio_config"};
  if (const char* env = std::getenv("OCIO"); env && *env) return {env, "from $OCIO"};

  std::vector<std::string> tried;
  if (const char* env = std::getenv("BARCAST_DATA_DIR"); env && *env)
    tried.push_back(std::string(env) + "/ocio/config.ocio");
#ifdef BARCAST_INSTALL_DATA_DIR
  tried.push_back(std::string(BARCAST_INSTALL_DATA_DIR) + "/ocio/config.ocio");
#endif
#ifdef BARCAST_SOURCE_DATA_DIR
  tried.push_back(std::string(BARCAST_SOURCE_DATA_DIR) + "/ocio/config.ocio");
#endif
  std::string list;
  for (const std::string& candidate : tried) {
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return {candidate, "shipped with barcast"};
    list += (list.empty() ? "" : ", ") + candidate;
  }
  throw Error("cannot find barcast's shipped OCIO config (tried: " + (list.empty() ? "no candidates" : list) +
              "); set $OCIO to an OCIO config, or $BARCAST_DATA_DIR to barcast's data directory");
}

/// "display: view, view; display: ..." for the config's active displays, so an error about a
/// mistyped display or view shows what would have worked (OCIO's own messages do not).
std::string describe_displays(const OCIO::Config& config) {
  std::string text;
  for (int d = 0; d < config.getNumDisplays(); ++d) {
    const char* display = config.getDisplay(d);
    text += std::string(d ? "; " : "") + display + ":";
    for (int v = 0; v < config.getNumViews(display); ++v)
      text += std::string(v ? ", " : " ") + config.getView(display, v);
  }
  return text.empty() ? "no displays" : text;
}

/// Builds the CPU processor for `processor`. OCIO 2.1 reads $OCIO_OPTIMIZATION_FLAGS here through
/// GetEnvVariable(), which returns a shared static buffer (documented as not thread safe), so
/// concurrent builds race; serialising just this step keeps write_image safe to call in parallel.
OCIO::ConstCPUProcessorRcPtr cpu_processor(const OCIO::ConstProcessorRcPtr& processor) {
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  return processor->getDefaultCPUProcessor();
}

/// Composites premultiplied colour over the background and converts it from scene_linear to the
/// chosen display/view, returning packed RGB floats in display code values.
std::vector<float> display_rgb(const FrameBuffer& fb, const std::string& path, const ImageWriteOptions& opt) {
  const size_t n = size_t(fb.width) * size_t(fb.height);
  std::vector<float> rgb(n * 3);
  for (size_t i = 0; i < n; ++i) {
    const float uncovered = 1.0f - fb.a[i];
    rgb[i * 3 + 0] = fb.r[i] + uncovered * opt.background[0];
    rgb[i * 3 + 1] = fb.g[i] + uncovered * opt.background[1];
    rgb[i * 3 + 2] = fb.b[i] + uncovered * opt.background[2];
  }

  ConfigChoice config_choice;
  try {
    config_choice = choose_ocio_config(opt);
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
  std::string display = opt.display, view = opt.view;
  OCIO::ConstConfigRcPtr config;
  try {
    // Loaded per call rather than cached globally: configs are small, and this keeps
    // concurrent writes with different configs (or a changed $OCIO) independent.
    config = OCIO::Config::CreateFromFile(config_choice.path.c_str());
    if (display.empty()) display = config->getDefaultDisplay();
    if (view.empty()) view = config->getDefaultView(display.c_str());
    OCIO::DisplayViewTransformRcPtr transform = OCIO::DisplayViewTransform::Create();
    transform->setSrc(OCIO::ROLE_SCENE_LINEAR);
    transform->setDisplay(display.c_str());
    transform->setView(view.c_str());
    OCIO::PackedImageDesc desc(rgb.data(), fb.width, fb.height, 3);
    cpu_processor(config->getProcessor(transform))->apply(desc);
  } catch (const OCIO::Exception& e) {
    throw Error(path + ": OpenColorIO config '" + config_choice.path + "' (" + config_choice.origin +
                "), display '" + display + "', view '" + view + "': " + e.what() +
                (config ? " (available: " + describe_displays(*config) + ")" : ""));
  }
  return rgb;
}

void write_with_oiio(const std::string& path, const fs::path& tmp, const char* plugin, const OIIO::ImageSpec& spec,
                     const float* pixels) {
  std::unique_ptr<OIIO::ImageOutput> out = OIIO::ImageOutput::create(plugin);
  if (!out) throw Error(path + ": OpenImageIO has no '" + plugin + "' writer: " + OIIO::geterror());
  if (!out->open(tmp.string(), spec) || !out->write_image(OIIO::TypeFloat, pixels) || !out->close())
    throw Error(path + ": cannot write image: " + out->geterror());
}

}  // namespace

std::string resolve_ocio_config(const ImageWriteOptions& opt) { return choose_ocio_config(opt).path; }

void ImageWriteOptions::set_camera(const View& view) {
  // glm is column-major with column vectors, so its storage order is the row-vector (Imath) matrix
  // written row by row: exactly what the EXR attributes hold.
  const glm::dmat4 to_camera = view.world_to_camera(), to_screen = glm::inverse(view.m_to_world());
  has_camera = true;
  for (int k = 0; k < 16; ++k) {
    world_to_camera[k] = float(to_camera[k / 4][k % 4]);
    world_to_ndc[k] = float(to_screen[k / 4][k % 4]);
  }
}

void check_image_path(const std::string& path) {
  format_for(path);
  check_output_directory(path);
}

void write_image(const FrameBuffer& fb, const std::string& path, const ImageWriteOptions& opt) {
  const Format format = format_for(path);
  check_frame(fb, path);

  // Everything that can fail on input (colour management included) happens before any file exists.
  std::vector<float> pixels;
  OIIO::ImageSpec spec;
  if (format.display_type == OIIO::TypeUnknown) {
    spec = exr_spec(fb, opt);
    pixels = interleave_aovs(fb);
  } else {
    if (fb.r.empty()) throw Error(path + ": a display image needs the colour channels, which were not rendered");
    spec = OIIO::ImageSpec(fb.width, fb.height, 3, format.display_type);
    spec.attribute("oiio:dither", 0);  // deterministic output: identical frames give identical files
    pixels = display_rgb(fb, path, opt);
  }

  // A symlink is followed: the file it points to is replaced, and the link stays.
  AtomicFile file(path);
  write_with_oiio(path, file.temporary(), format.oiio_plugin, spec, pixels.data());
  file.commit(path);
}

}  // namespace barcast
