#include "texture_json.h"

#include <algorithm>
#include <filesystem>

#include "vdb_file.h"

namespace barcast::detail {

namespace {

int texture_named(const Value& v, const std::map<std::string, int>& names) {
  const std::string name = v.string();
  auto it = names.find(name);
  if (it == names.end()) v.fail("unknown texture \"" + name + "\"");
  return it->second;
}

// A colour, or the name of the texture that gives it.
ColorInput color_input(const Value& v, const std::map<std::string, int>& names) {
  if (v.raw().is_string()) return {glm::dvec3(1), texture_named(v, names)};
  return {v.color(), -1};
}

Mapping parse_mapping(const Value& v, const TextureJsonContext& ctx) {
  Mapping m;
  if (v.raw().is_string()) v.fail("expected an object {\"type\": ..., \"transform\": ...}");
  v.expect_object({"type", "transform", "sharpness"});
  using K = Mapping::Kind;
  m.kind = v["type"].choice<K>({{"linear", K::Linear},
                                {"planar", K::Planar},
                                {"cylindrical", K::Cylindrical},
                                {"spherical", K::Spherical},
                                {"triplanar", K::Triplanar}});
  if (v.has("transform")) m.object_to_mapping = glm::inverse(ctx.transform(v["transform"]));
  if (v.has("sharpness")) {
    if (m.kind != Mapping::Kind::Triplanar) v["sharpness"].fail("only for \"triplanar\"");
    m.sharpness = v["sharpness"].positive();
  }
  return m;
}

Texture::Wrap parse_wrap(const Value& v) {
  using W = Texture::Wrap;
  return v.choice<W>({{"black", W::Black}, {"clamp", W::Clamp}, {"periodic", W::Periodic}, {"mirror", W::Mirror}});
}

ColorRamp parse_ramp(const Value& v) {
  v.array(1);
  ColorRamp r;
  for (size_t k = 0; k < v.size(); ++k) {
    const Value stop = v.at(k);
    if (!stop.raw().is_array() || stop.size() != 2) stop.fail("expected [position, [r, g, b]]");
    const double s = stop.at(0).number();
    if (!r.stops.empty() && !(s > r.stops.back().first)) stop.at(0).fail("ramp positions must increase");
    r.stops.emplace_back(s, stop.at(1).color());
  }
  return r;
}

Texture parse_texture(const Value& v, const std::string& name, const TextureJsonContext& ctx,
                      const std::map<std::string, int>& names) {
  Texture t;
  t.name = name;
  t.where = v.source() + ": " + v.path();
  const std::string type = v["type"].string();
  auto file = [&] {
    const std::string f = ctx.resolve(v["file"].string());
    if (!std::filesystem::exists(f)) v["file"].fail("no such file: " + f);
    return f;
  };
  auto image_options = [&] {
    t.file = file();
    using F = Texture::Filter;
    if (v.has("filter"))
      t.filter = v["filter"].choice<F>(
          {{"nearest", F::Nearest}, {"bilinear", F::Bilinear}, {"trilinear", F::Trilinear}, {"anisotropic", F::Anisotropic}});
    if (v.has("wrap")) {
      const Value w = v["wrap"];
      if (w.raw().is_array()) {
        if (w.size() != 2) w.fail("expected a wrap mode or [s mode, t mode]");
        t.wrap_s = parse_wrap(w.at(0)), t.wrap_t = parse_wrap(w.at(1));
      } else {
        t.wrap_s = t.wrap_t = parse_wrap(w);
      }
    }
  };
  // Keys every texture takes, then each kind's own.
  std::vector<const char*> keys = {"type", "mapping", "tint", "description"};
  auto allow = [&](std::initializer_list<const char*> own) { keys.insert(keys.end(), own.begin(), own.end()); };
  if (type == "image") {
    allow({"file", "filter", "wrap", "colorspace"});
    t.kind = Texture::Kind::Image;
  } else if (type == "contour") {
    allow({"file", "filter", "wrap", "inside", "outside"});
    t.kind = Texture::Kind::Contour;
  } else if (type == "grid") {
    allow({"file", "grid", "ramp", "inside", "outside"});
    t.kind = Texture::Kind::FloatGrid;  // or Vec3Grid: the grid's value type decides below
  } else if (type == "expression") {
    allow({"formula", "define", "file", "ramp", "inside", "outside"});
    t.kind = Texture::Kind::Expression;
  } else if (type == "object") {
    allow({"object", "ramp", "inside", "outside"});
    t.kind = Texture::Kind::Object;
  } else {
    v["type"].fail("expected \"image\", \"contour\", \"grid\", \"expression\" or \"object\"");
  }
  v.expect_keys(keys);
  if (v.has("mapping")) t.mapping = parse_mapping(v["mapping"], ctx);
  if (v.has("tint")) t.tint = color_input(v["tint"], names);
  if (v.has("inside")) t.inside = color_input(v["inside"], names);
  if (v.has("outside")) t.outside = color_input(v["outside"], names);
  t.colours_given = v.has("inside") || v.has("outside");
  if (v.has("ramp")) {
    if (v.has("inside") || v.has("outside")) v["ramp"].fail("give either \"ramp\" or \"inside\"/\"outside\" colours");
    t.ramp = parse_ramp(v["ramp"]);
  }
  switch (t.kind) {
    case Texture::Kind::Image:
      image_options();
      using C = Texture::ColorSpace;
      if (v.has("colorspace"))
        t.color_space = v["colorspace"].choice<C>({{"auto", C::Auto}, {"linear", C::Linear}, {"srgb", C::SRGB}});
      break;
    case Texture::Kind::Contour:
      image_options();
      break;
    case Texture::Kind::Expression: {
      // The formula's own keys only: "inside" is a colour here, not expression_of's sign convention.
      nlohmann::json e = nlohmann::json::object();
      for (const char* k : {"formula", "define", "file"})
        if (v.has(k)) e[k] = v.raw().at(k);
      if (e.contains("file")) e["inside"] = "negative";
      else e["inside"] = "positive";
      t.expression = std::make_shared<const expr::Tape>(ctx.expression(Value(e, v.path(), v.source())));
      break;
    }
    case Texture::Kind::Object: {
      // A texture's object is a function only: what would shade or label it has no effect.
      std::function<void(const Value&)> unshaded = [&](const Value& o) {
        for (const char* k : {"material", "textures", "id"})
          if (o.has(k)) o[k].fail("has no effect in a texture's object (only its function is used)");
        if (o.has("children") && o["children"].raw().is_array())
          for (size_t i = 0; i < o["children"].size(); ++i) unshaded(o["children"].at(i));
        if (o.has("child")) unshaded(o["child"]);
      };
      unshaded(v["object"]);
      t.object = std::make_shared<const Node>(ctx.object(v["object"]));
      break;
    }
    case Texture::Kind::FloatGrid:
    case Texture::Kind::Vec3Grid: {
      const std::string f = file(), g = v.has("grid") ? v["grid"].string() : "";
      try {
        std::string value_type;
        for (const VdbGridInfo& info : read_vdb_info(f))
          if (g.empty() ? (info.value_type == "float" || info.value_type == "vec3s") : info.name == g) {
            value_type = info.value_type;
            break;
          }
        if (value_type == "vec3s") {
          t.kind = Texture::Kind::Vec3Grid;
          t.vec3_grid = read_vec3_grid(f, g);
        } else {
          // read_float_grid names the file and grid and says what is wrong (missing, not floats, ...).
          t.kind = Texture::Kind::FloatGrid;
          t.float_grid = read_float_grid(f, g);
        }
      } catch (const Error& e) {
        v["file"].fail(e.what());  // the file's own message, placed in the scene
      }
      if (t.kind == Texture::Kind::Vec3Grid)
        for (const char* k : {"ramp", "inside", "outside"})
          if (v.has(k)) v[k].fail("a vec3 grid is a colour already");
    }
  }
  return t;
}

}  // namespace

void parse_textures(const Value& v, const TextureJsonContext& ctx, std::vector<Texture>& out,
                    std::map<std::string, int>& names) {
  if (!v.raw().is_object()) v.fail("expected an object of named textures");
  // Names first: textures may refer to ones defined after them.
  const int first = int(out.size());
  int index = first;
  for (auto it = v.raw().begin(); it != v.raw().end(); ++it) names[it.key()] = index++;
  for (auto it = v.raw().begin(); it != v.raw().end(); ++it)
    out.push_back(parse_texture(v[it.key().c_str()], it.key(), ctx, names));
  // Reference cycles: depth-first, a texture on the current path met again is one.
  std::vector<int> state(out.size(), 0);  // 0 unseen, 1 on the path, 2 done
  std::vector<int> path;
  std::function<void(int)> visit = [&](int i) {
    state[size_t(i)] = 1;
    path.push_back(i);
    const Texture& t = out[size_t(i)];
    for (const ColorInput* c : {&t.tint, &t.inside, &t.outside}) {
      if (c->texture < 0) continue;
      if (state[size_t(c->texture)] == 1) {
        std::string cycle;
        auto from = std::find(path.begin(), path.end(), c->texture);
        for (auto p = from; p != path.end(); ++p) cycle += out[size_t(*p)].name + " -> ";
        v.fail("reference cycle: " + cycle + out[size_t(c->texture)].name);
      }
      if (state[size_t(c->texture)] == 0) visit(c->texture);
    }
    path.pop_back();
    state[size_t(i)] = 2;
  };
  for (size_t i = size_t(first); i < out.size(); ++i)
    if (state[i] == 0) visit(int(i));
}

void parse_bindings(const Value& v, const std::map<std::string, int>& names,
                    std::array<TextureBinding, kPropertyCount>& out) {
  if (!v.raw().is_object()) v.fail("expected an object {\"property\": \"texture\", ...}");
  for (auto it = v.raw().begin(); it != v.raw().end(); ++it) {
    const Value b = v[it.key().c_str()];
    size_t k = 0;
    while (k < kPropertyCount && it.key() != kPropertyNames[k]) ++k;
    if (k == kPropertyCount) {
      std::string list;
      for (const char* p : kPropertyNames) list += (list.empty() ? "" : ", ") + std::string(p);
      b.fail("unknown property (expected one of: " + list + ")");
    }
    TextureBinding tb;
    if (b.raw().is_string()) {
      tb.texture = texture_named(b, names);
    } else {
      b.expect_object({"texture", "scale", "offset"});
      tb.texture = texture_named(b["texture"], names);
      if (b.has("scale")) tb.scale = b["scale"].number();
      if (b.has("offset")) tb.offset = b["offset"].number();
    }
    out[k] = tb;
  }
}

}  // namespace barcast::detail
