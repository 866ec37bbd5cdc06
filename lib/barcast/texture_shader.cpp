#include "texture_shader.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <mutex>

#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <OpenImageIO/imagecache.h>
#include <OpenImageIO/texture.h>
#include <openvdb/tools/Interpolation.h>

#include "contour_texture.h"
#include "error.h"
#include "expr_eval.h"
#include "mapping.h"
#include "work_scene.h"

namespace barcast {

namespace {

double luminance(const glm::dvec3& c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; }

double srgb_to_linear(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }

double smoothstep(double e0, double e1, double x) {
  if (!(e1 > e0)) return x >= e0 ? 1.0 : 0.0;
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

OIIO::TextureOpt::Wrap oiio_wrap(Texture::Wrap w) {
  switch (w) {
    case Texture::Wrap::Black: return OIIO::TextureOpt::WrapBlack;
    case Texture::Wrap::Clamp: return OIIO::TextureOpt::WrapClamp;
    case Texture::Wrap::Mirror: return OIIO::TextureOpt::WrapMirror;
    case Texture::Wrap::FromFile: return OIIO::TextureOpt::WrapDefault;
    default: return OIIO::TextureOpt::WrapPeriodic;
  }
}

/// The process's texture system, made on first use and kept: its cache of tiles and of the MIP
/// pyramids made for plain images serves every later frame, as a renderer's texture cache should.
OIIO::TextureSystem& texture_system() {
  static OIIO::TextureSystem* ts = [] {
    OIIO::TextureSystem* t = OIIO::TextureSystem::create(false);
    t->attribute("automip", 1);  // plain images get their MIP pyramid on first use
    t->attribute("autotile", 64);
    t->attribute("accept_untiled", 1);
    t->attribute("max_memory_MB", 1024.0f);
    return t;
  }();
  return *ts;
}

/// OpenImageIO's per-thread states, reused from frame to frame and never destroyed: OIIO 2.4 keeps
/// pointers to every one it made for its statistics (reset_stats and getattribute read them).
class PerthreadPool {
 public:
  OIIO::TextureSystem::Perthread* take() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (free_.empty()) return texture_system().create_thread_info();
    OIIO::TextureSystem::Perthread* p = free_.back();
    free_.pop_back();
    return p;
  }
  void give_back(OIIO::TextureSystem::Perthread* p) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(p);
  }
  static PerthreadPool& instance() {
    static PerthreadPool* pool = new PerthreadPool;  // like the texture system, kept to the end
    return *pool;
  }

 private:
  std::mutex mutex_;
  std::vector<OIIO::TextureSystem::Perthread*> free_;
};

/// The cache counters that grow (bytes read, tiles made).
struct CacheCounters {
  uint64_t bytes_read = 0, tiles = 0;
};
CacheCounters cache_counters(OIIO::TextureSystem& ts) {
  CacheCounters c;
  long long v = 0;
  int i = 0;
  if (ts.imagecache()->getattribute("stat:bytes_read", OIIO::TypeInt64, &v)) c.bytes_read = uint64_t(v);
  if (ts.imagecache()->getattribute("stat:tiles_created", OIIO::TypeInt, &i)) c.tiles = uint64_t(i);
  return c;
}

}  // namespace

/// A SurfacePoint in the textured object's frame.
struct TextureShader::ObjectPoint {
  glm::dvec3 p, n, dpdx, dpdy;
};

struct TextureShader::Impl {
  OIIO::TextureSystem* ts = nullptr;
  struct Image {
    OIIO::TextureSystem::TextureHandle* handle = nullptr;
    int channels = 0;
    int width = 1, height = 1;
    bool decode_srgb = false;
    OIIO::TextureOpt opt;
  };
  std::vector<Image> images;  ///< per texture (image and contour kinds)
  /// Object textures as a scene of their own, in T space.
  std::vector<std::unique_ptr<WorkScene>> objects;
  mutable std::atomic<uint64_t> lookups{0};
  uint64_t bytes_read_before = 0, tiles_before = 0;  ///< the cache's counters when the frame began
};

struct TextureShader::Thread {
  OIIO::TextureSystem::Perthread* oiio = nullptr;
  std::vector<std::unique_ptr<openvdb::FloatGrid::ConstAccessor>> float_access;
  std::vector<std::unique_ptr<openvdb::Vec3SGrid::ConstAccessor>> vec3_access;
  std::vector<double> expr_scratch;
  std::vector<WorkScene::PointSample> samples;
  uint64_t lookups = 0;
  std::atomic<uint64_t>* total_lookups = nullptr;
};

TextureShader::ObjectPoint TextureShader::object_point(const SurfacePoint& sp) {
  const glm::dmat3 lin(sp.world_to_object);
  return {glm::dvec3(sp.world_to_object * glm::dvec4(sp.p, 1)), glm::transpose(glm::inverse(lin)) * sp.n,
          lin * sp.dpdx, lin * sp.dpdy};
}

TextureShader::TextureShader(const Scene& scene, const View& view) : scene_(scene), impl_(std::make_unique<Impl>()) {
  impl_->images.resize(scene.textures.size());
  impl_->objects.resize(scene.textures.size());
  if (std::any_of(scene.textures.begin(), scene.textures.end(), [](const Texture& t) { return t.reads_image(); })) {
    impl_->ts = &texture_system();
    const CacheCounters c = cache_counters(*impl_->ts);
    impl_->bytes_read_before = c.bytes_read, impl_->tiles_before = c.tiles;
  }
  for (size_t i = 0; i < scene.textures.size(); ++i) {
    const Texture& t = scene.textures[i];
    if (t.kind == Texture::Kind::Object) {
      impl_->objects[i] = std::make_unique<WorkScene>(*t.object, view);
      continue;
    }
    if (!t.reads_image()) continue;
    Impl::Image& im = impl_->images[i];
    const OIIO::ustring name(t.file);
    // A file changed on disk since it was cached is read again (a sequence re-rendered after an
    // artist's edit); an unchanged one keeps its tiles and MIP levels from earlier frames.
    impl_->ts->invalidate(name, false);
    im.handle = impl_->ts->get_texture_handle(name);
    OIIO::ImageSpec spec;
    if (!im.handle || !impl_->ts->get_imagespec(im.handle, nullptr, 0, spec)) {
      std::string why = impl_->ts->geterror();
      throw Error(t.file + ": " + t.where + ": cannot read the texture" + (why.empty() ? "" : ": " + why));
    }
    im.channels = spec.nchannels;
    im.width = spec.width, im.height = spec.height;
    if (t.kind == Texture::Kind::Contour && spec.get_int_attribute("barcast:contour", 0) != 1)
      throw Error(t.file + ": " + t.where + ": not a contour texture (no barcast:contour metadata; make one with " +
                  "`barcast texture contour`)");
    // sRGB-encoded images are decoded to scene-linear: those tagged sRGB, and untagged 8-bit
    // images that are not texture files (maketx and `barcast texture make` write linear ones).
    const std::string cs = spec.get_string_attribute("oiio:ColorSpace");
    const bool texture_file = !spec.get_string_attribute("textureformat").empty();
    const bool srgb_tagged = OIIO::Strutil::iequals(cs, "sRGB");
    const bool untagged_8bit = cs.empty() && spec.format.basetype == OIIO::TypeDesc::UINT8 && !texture_file;
    im.decode_srgb = t.kind == Texture::Kind::Image &&
                     (t.color_space == Texture::ColorSpace::SRGB ||
                      (t.color_space == Texture::ColorSpace::Auto && (srgb_tagged || untagged_8bit)));
    // Wrap modes left to the file: its "wrapmodes" if it has them, else periodic (tiling).
    const bool file_wraps = !spec.get_string_attribute("wrapmodes").empty();
    auto wrap = [&](Texture::Wrap w) { return w == Texture::Wrap::FromFile && !file_wraps ? Texture::Wrap::Periodic : w; };
    OIIO::TextureOpt& o = im.opt;
    o.swrap = oiio_wrap(wrap(t.wrap_s)), o.twrap = oiio_wrap(wrap(t.wrap_t));
    o.interpmode = OIIO::TextureOpt::InterpBilinear;
    switch (t.filter) {
      case Texture::Filter::Nearest:
        o.mipmode = OIIO::TextureOpt::MipModeNoMIP, o.interpmode = OIIO::TextureOpt::InterpClosest;
        break;
      case Texture::Filter::Bilinear: o.mipmode = OIIO::TextureOpt::MipModeNoMIP; break;
      case Texture::Filter::Trilinear: o.mipmode = OIIO::TextureOpt::MipModeTrilinear; break;
      case Texture::Filter::Anisotropic:
        o.mipmode = OIIO::TextureOpt::MipModeAniso;
        // OIIO's kernel is wider than the pixel: at 0.75 of its width, on a checkerboard at 75-85
        // degrees against a supersampled box-filtered reference, the RMSE falls from 0.085 to
        // 0.035, the contrast lost from 14% to 1% and the aliasing from 0.070 to 0.034 (at 60-75
        // the aliasing rises from 0.026 to 0.031). bench/README.md, Textures.
        o.swidth = o.twidth = 0.75f;
        break;
    }
  }
}

TextureShader::~TextureShader() = default;

std::unique_ptr<TextureShader::Thread, void (*)(TextureShader::Thread*)> TextureShader::thread() const {
  auto* t = new Thread;
  if (impl_->ts) t->oiio = PerthreadPool::instance().take();
  t->float_access.resize(scene_.textures.size());
  t->vec3_access.resize(scene_.textures.size());
  t->total_lookups = &impl_->lookups;
  return {t, [](Thread* p) {
            *p->total_lookups += p->lookups;
            if (p->oiio) PerthreadPool::instance().give_back(p->oiio);
            delete p;
          }};
}

Material TextureShader::apply(const Material& m, const SurfacePoint& sp, Thread& t) const {
  const ObjectPoint op = object_point(sp);
  Material out = m;
  // Each texture once, however many properties it sets.
  std::array<std::pair<int, TextureSample>, kPropertyCount> seen;
  size_t n_seen = 0;
  for (size_t k = 0; k < kPropertyCount; ++k) {
    const TextureBinding& b = m.textures[k];
    if (!b.bound()) continue;
    size_t at = 0;
    while (at < n_seen && seen[at].first != b.texture) ++at;
    if (at == n_seen) seen[n_seen++] = {b.texture, sample(b.texture, op, t)};
    const TextureSample& s = seen[at].second;
    const glm::dvec3 c = b.offset + b.scale * s.color;
    const double v = b.offset + b.scale * s.scalar;
    switch (Property(k)) {
      case Property::Color: out.color = glm::max(c, glm::dvec3(0)); break;
      case Property::Emission: out.emission = glm::max(c, glm::dvec3(0)); break;
      case Property::Ambient: out.ambient = std::max(v, 0.0); break;
      case Property::Diffuse: out.diffuse = std::max(v, 0.0); break;
      case Property::Specular: out.specular = std::max(v, 0.0); break;
      case Property::Shininess: out.shininess = std::max(v, 1e-3); break;
      case Property::Opacity: out.opacity = std::clamp(v, 0.0, 1.0); break;
    }
  }
  return out;
}

glm::dvec3 TextureShader::input(const ColorInput& c, const ObjectPoint& op, Thread& t) const {
  return c.texture >= 0 ? sample(c.texture, op, t).color : c.value;
}

glm::dvec3 TextureShader::between(const Texture& tex, double a, const ObjectPoint& op, Thread& t) const {
  // Only the side that shows is evaluated (an inside or outside that is itself a texture costs a
  // lookup): glm::mix at 0 or 1 is that side bit for bit.
  if (a <= 0) return input(tex.outside, op, t);
  if (a >= 1) return input(tex.inside, op, t);
  return glm::mix(input(tex.outside, op, t), input(tex.inside, op, t), a);
}

TextureSample TextureShader::sample(int index, const ObjectPoint& op, Thread& t) const {
  const Texture& tex = scene_.textures[size_t(index)];
  std::array<MappedFootprint, 3> fp;
  const int n = map_footprint(tex.mapping, op.p, op.n, op.dpdx, op.dpdy, fp);
  TextureSample sum;
  for (int k = 0; k < n; ++k) {
    const MappedFootprint& f = fp[size_t(k)];
    TextureSample s;
    // A scalar field's value and how much it changes across the pixel (for a one-pixel edge).
    auto scalar_field = [&](auto&& value) {
      const double v = value(f.uvw);
      s.scalar = v;
      if (!tex.ramp.empty()) {
        s.color = tex.ramp.at(v);
        return;
      }
      if (!tex.two_colour()) {
        s.color = glm::dvec3(v);
        return;
      }
      const double ex = value(f.uvw + f.duvw_dx) - v, ey = value(f.uvw + f.duvw_dy) - v;
      const double width = std::sqrt(ex * ex + ey * ey);
      const double a = std::isfinite(width) ? smoothstep(-width / 2, width / 2, v) : (v >= 0 ? 1.0 : 0.0);
      s.color = between(tex, a, op, t);
    };
    switch (tex.kind) {
      case Texture::Kind::Image:
      case Texture::Kind::Contour: {
        const Impl::Image& im = impl_->images[size_t(index)];
        OIIO::TextureOpt opt = im.opt;
        // T's v goes up, an image's t down its rows.
        const float s0 = float(f.uvw.x), t0 = float(1 - f.uvw.y);
        const float dsdx = float(f.duvw_dx.x), dtdx = float(-f.duvw_dx.y), dsdy = float(f.duvw_dy.x),
                    dtdy = float(-f.duvw_dy.y);
        float r[4] = {0, 0, 0, 0}, rs[4] = {0, 0, 0, 0}, rt[4] = {0, 0, 0, 0};
        const int nc = std::min(im.channels, 4);
        ++t.lookups;
        if (tex.kind == Texture::Kind::Contour) {
          impl_->ts->texture(im.handle, t.oiio, opt, s0, t0, dsdx, dtdx, dsdy, dtdy, 2, r, rs, rt);
          // Distance change across the pixel, in texels: the edge is ramped over that width.
          const double gx = rs[1] * dsdx + rt[1] * dtdx, gy = rs[1] * dsdy + rt[1] * dtdy;
          double width = std::sqrt(gx * gx + gy * gy);
          if (!(width > 0)) {
            const double fx = std::hypot(dsdx * im.width, dtdx * im.height), fy = std::hypot(dsdy * im.width, dtdy * im.height);
            width = std::max(fx, fy);
          }
          const double a = contour_alpha(r[0], r[1], width);
          s.scalar = a;
          s.color = between(tex, a, op, t);
          break;
        }
        impl_->ts->texture(im.handle, t.oiio, opt, s0, t0, dsdx, dtdx, dsdy, dtdy, nc, r);
        glm::dvec3 c = nc >= 3 ? glm::dvec3(r[0], r[1], r[2]) : glm::dvec3(r[0]);
        if (im.decode_srgb) c = {srgb_to_linear(c.r), srgb_to_linear(c.g), srgb_to_linear(c.b)};
        s.color = c;
        s.scalar = nc >= 3 ? luminance(c) : c.r;
        break;
      }
      case Texture::Kind::FloatGrid: {
        auto& acc = t.float_access[size_t(index)];
        if (!acc) acc = std::make_unique<openvdb::FloatGrid::ConstAccessor>(tex.float_grid->getConstAccessor());
        const openvdb::math::Transform& xf = tex.float_grid->transform();
        scalar_field([&](const glm::dvec3& u) {
          return double(openvdb::tools::BoxSampler::sample(*acc, xf.worldToIndex(openvdb::Vec3d(u.x, u.y, u.z))));
        });
        break;
      }
      case Texture::Kind::Vec3Grid: {
        auto& acc = t.vec3_access[size_t(index)];
        if (!acc) acc = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(tex.vec3_grid->getConstAccessor());
        const openvdb::Vec3s v = openvdb::tools::BoxSampler::sample(
            *acc, tex.vec3_grid->transform().worldToIndex(openvdb::Vec3d(f.uvw.x, f.uvw.y, f.uvw.z)));
        s.color = {v.x(), v.y(), v.z()};
        s.scalar = luminance(s.color);
        break;
      }
      case Texture::Kind::Expression:
        scalar_field([&](const glm::dvec3& u) { return expr::eval(*tex.expression, u.x, u.y, u.z, t.expr_scratch); });
        break;
      case Texture::Kind::Object: {
        const WorkScene& ws = *impl_->objects[size_t(index)];
        scalar_field([&](const glm::dvec3& u) { return ws.sample_world(ws.tape(), u, t.samples).value; });
        break;
      }
    }
    sum.color += f.weight * s.color;
    sum.scalar += f.weight * s.scalar;
  }
  if (tex.tint.texture >= 0 || tex.tint.value != glm::dvec3(1)) sum.color *= input(tex.tint, op, t);
  return sum;
}

TextureStats TextureShader::stats() const {
  TextureStats s;
  if (!impl_->ts) return s;
  const CacheCounters c = cache_counters(*impl_->ts);
  s.bytes_read = c.bytes_read - impl_->bytes_read_before;
  s.tiles = c.tiles - impl_->tiles_before;
  long long v = 0;
  int i = 0;
  if (impl_->ts->imagecache()->getattribute("stat:cache_memory_used", OIIO::TypeInt64, &v)) s.cache_memory = uint64_t(v);
  if (impl_->ts->imagecache()->getattribute("stat:unique_files", OIIO::TypeInt, &i)) s.files = uint64_t(i);
  s.lookups = impl_->lookups.load();
  return s;
}

}  // namespace barcast
