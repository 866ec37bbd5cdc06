#include "scene_json.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <tuple>
#include <set>
#include <sstream>

#include <glm/vector_relational.hpp>
#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "error.h"
#include "expression_density.h"
#include "expr_lower.h"
#include "expr_parse.h"
#include "expr_tape.h"
#include "expr_vm.h"
#include "height_grid.h"
#include "json_file.h"
#include "json_value.h"
#include "texture_json.h"
#include "vdb_scene.h"

namespace barcast {

namespace {

using nlohmann::json;
using detail::Value;
using detail::TextureJsonContext;
using detail::parse_bindings;
using detail::parse_textures;

// An orthonormal frame whose local +z is `axis`.
glm::dmat4 frame_along(const glm::dvec3& axis) {
  glm::dvec3 z = glm::normalize(axis);
  glm::dvec3 t = std::fabs(z.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
  glm::dvec3 x = glm::normalize(glm::cross(t, z)), y = glm::cross(z, x);
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(x, 0), m[1] = glm::dvec4(y, 0), m[2] = glm::dvec4(z, 0);
  return m;
}

glm::dmat4 parse_transform(const Value& v) {
  v.expect_object({"translate", "rotate", "scale", "matrix"});
  if (v.has("matrix")) {
    if (v.has("translate") || v.has("rotate") || v.has("scale"))
      v.fail("\"matrix\" cannot be combined with translate/rotate/scale");
    Value m = v["matrix"];
    if (!m.raw().is_array() || m.size() != 16) m.fail("expected 16 numbers (row-major 4x4)");
    glm::dmat4 r;
    for (int row = 0; row < 4; ++row)
      for (int col = 0; col < 4; ++col) r[col][row] = m.at(size_t(row * 4 + col)).number();
    if (r[0][3] != 0 || r[1][3] != 0 || r[2][3] != 0 || r[3][3] != 1)
      m.fail("expected an affine matrix (last row 0 0 0 1)");
    if (std::fabs(glm::determinant(glm::dmat3(r))) < 1e-300) m.fail("matrix is singular");
    return r;
  }
  glm::dmat4 s(1.0), rot(1.0), t(1.0);
  if (v.has("scale")) {
    Value sv = v["scale"];
    glm::dvec3 k = sv.raw().is_array() ? sv.vec3() : glm::dvec3(sv.number());
    if (k.x == 0 || k.y == 0 || k.z == 0) sv.fail("scale factors must be non-zero");
    s = glm::scale(glm::dmat4(1.0), k);
  }
  if (v.has("rotate")) {
    glm::dvec3 a = v["rotate"].vec3();
    rot = glm::rotate(glm::dmat4(1.0), glm::radians(a.z), {0, 0, 1}) *
          glm::rotate(glm::dmat4(1.0), glm::radians(a.y), {0, 1, 0}) *
          glm::rotate(glm::dmat4(1.0), glm::radians(a.x), {1, 0, 0});
  }
  if (v.has("translate")) t = glm::translate(glm::dmat4(1.0), v["translate"].vec3());
  return t * rot * s;
}

Quadric q_from(std::array<double, 10> c) { return Quadric::from_coefficients(c); }

struct Parser {
  const std::string& source;
  std::map<std::string, int> materials;
  std::vector<Material>* material_list = nullptr;  ///< the scene's: objects' "textures" add to them
  std::map<std::string, int> textures = {};
  const std::vector<Texture>* texture_list = nullptr;  ///< the scene's, by the indices in `textures`
  /// Grids already loaded (file, grid, isovalue): a grid used twice is read once.
  std::map<std::tuple<std::string, std::string, double>, std::shared_ptr<const GridObject>> grids = {};

  /// A .vdb path as written in the scene: relative to the scene file's folder.
  std::string resolve(const std::string& file) const {
    std::filesystem::path p(file);
    if (p.is_absolute()) return file;
    return (std::filesystem::path(source).parent_path() / p).lexically_normal().string();
  }

  static constexpr const char* kCommon[] = {"type", "material", "textures", "displace", "id", "transform", "name"};

  void common(const Value& v, Node& n, std::initializer_list<const char*> own) {
    std::vector<const char*> allowed(std::begin(kCommon), std::end(kCommon));
    allowed.insert(allowed.end(), own.begin(), own.end());
    v.expect_keys(allowed);
    if (v.has("material")) {
      Value m = v["material"];
      auto it = materials.find(m.string());
      if (it == materials.end()) m.fail("unknown material \"" + m.string() + "\"");
      n.material = it->second;
    }
    if (v.has("textures")) {
      // The object's own material (named, else the default) with these properties textured.
      Material m = (*material_list)[size_t(std::max(n.material, 0))];
      m.name = v.path();
      parse_bindings(v["textures"], textures, m.textures);
      n.material = int(material_list->size());
      material_list->push_back(m);
    }
    if (v.has("id")) n.id = v["id"].integer(1, 1 << 24);
    if (v.has("transform")) n.to_parent = parse_transform(v["transform"]);
    n.where = v.path();
  }

  Node quadric_node(Quadric q, const glm::dmat4& placement) {
    Node n;
    n.kind = NodeKind::Quadric;
    n.quadric = q;
    n.to_parent = placement;
    return n;
  }

  // A named quadric primitive: the canonical quadric in its own frame plus where that frame sits.
  // Keeping centres in the transform (not in the coefficients) is what keeps objects far from the
  // origin precise: the translation cancels against the camera before anything is squared.
  Node primitive(const Value& v, const std::string& type) {
    Node n;
    auto at = [&](const char* key) { return v.has(key) ? v[key].vec3() : glm::dvec3(0); };
    auto axis = [&]() { return v.has("axis") ? v["axis"].direction() : glm::dvec3(0, 1, 0); };
    // A primitive placed at `origin` along its axis; its textures keep the scene's axes (see
    // Node::texture_frame).
    auto placed_along_axis = [&](const char* origin) {
      const glm::dmat4 frame = frame_along(axis());
      n.texture_frame = glm::transpose(frame);
      return glm::translate(glm::dmat4(1.0), at(origin)) * frame;
    };
    if (type == "sphere") {
      common(v, n, {"center", "radius"});
      double r = v["radius"].positive();
      n = with(n, quadric_node(q_from({-1, -1, -1, 0, 0, 0, 0, 0, 0, r * r}), glm::translate(glm::dmat4(1.0), at("center"))));
    } else if (type == "ellipsoid") {
      common(v, n, {"center", "radii", "rotate"});
      Value rv = v["radii"];
      glm::dvec3 r = rv.vec3();
      if (r.x <= 0 || r.y <= 0 || r.z <= 0) rv.fail("expected three positive radii");
      glm::dmat4 place = glm::translate(glm::dmat4(1.0), at("center"));
      if (v.has("rotate")) {
        glm::dvec3 a = v["rotate"].vec3();
        place = place * glm::rotate(glm::dmat4(1.0), glm::radians(a.z), {0, 0, 1}) *
                glm::rotate(glm::dmat4(1.0), glm::radians(a.y), {0, 1, 0}) *
                glm::rotate(glm::dmat4(1.0), glm::radians(a.x), {1, 0, 0});
      }
      n = with(n, quadric_node(q_from({-1 / (r.x * r.x), -1 / (r.y * r.y), -1 / (r.z * r.z), 0, 0, 0, 0, 0, 0, 1}), place));
    } else if (type == "cylinder") {
      common(v, n, {"center", "axis", "radius", "height"});
      double r = v["radius"].positive();
      const glm::dmat4 place = placed_along_axis("center");
      Node cyl = quadric_node(q_from({-1, -1, 0, 0, 0, 0, 0, 0, 0, r * r}), place);
      if (v.has("height")) {
        double h = v["height"].positive() / 2;
        n = with(n, capped(cyl, quadric_node(q_from({0, 0, -1, 0, 0, 0, 0, 0, 0, h * h}), place), place));
      } else {
        n = with(n, cyl);
      }
    } else if (type == "cone") {
      common(v, n, {"apex", "axis", "angle", "height"});
      double a = v["angle"].in_range(1e-6, 89.999);
      double t = std::tan(glm::radians(a));
      const glm::dmat4 place = placed_along_axis("apex");
      // Double cone around +z: z^2 tan^2 - x^2 - y^2 >= 0.
      Node cone = quadric_node(q_from({-1, -1, t * t, 0, 0, 0, 0, 0, 0, 0}), place);
      if (v.has("height")) {
        double h = v["height"].positive() / 2;  // keep the nappe along +axis, up to the height
        n = with(n, capped(cone, quadric_node(q_from({0, 0, -1, 0, 0, 0, 0, 0, 2 * h, 0}), place), place));
      } else {
        n = with(n, cone);
      }
    } else if (type == "paraboloid") {
      common(v, n, {"vertex", "axis", "curvature"});
      double k = v["curvature"].positive();
      const glm::dmat4 place = placed_along_axis("vertex");
      n = with(n, quadric_node(q_from({-k, -k, 0, 0, 0, 0, 0, 0, 1, 0}), place));
    } else if (type == "hyperboloid") {
      common(v, n, {"center", "axis", "radius", "slope", "sheets"});
      double r = v["radius"].positive(), s = v.has("slope") ? v["slope"].positive() : 1.0;
      int sheets = v.has("sheets") ? v["sheets"].integer(1, 2) : 1;
      const glm::dmat4 place = placed_along_axis("center");
      // One sheet: x^2 + y^2 <= r^2 + s^2 z^2. Two sheets: s^2 z^2 >= x^2 + y^2 + r^2.
      Quadric q = sheets == 1 ? q_from({-1, -1, s * s, 0, 0, 0, 0, 0, 0, r * r}) : q_from({-1, -1, s * s, 0, 0, 0, 0, 0, 0, -r * r});
      n = with(n, quadric_node(q, place));
    } else if (type == "half_space") {
      common(v, n, {"normal", "point"});
      glm::dvec3 nn = v["normal"].direction();
      glm::dvec3 p = at("point");
      // Inside is the side the normal points away from: -(n.(x - p)) >= 0.
      n = with(n, quadric_node(q_from({0, 0, 0, 0, 0, 0, -nn.x, -nn.y, -nn.z, glm::dot(nn, p)}), glm::dmat4(1.0)));
    } else if (type == "quadric") {
      common(v, n, {"coefficients", "inside"});
      Value cv = v["coefficients"];
      if (!cv.raw().is_array() || cv.size() != 10) cv.fail("expected 10 numbers: xx yy zz xy xz yz x y z c");
      std::array<double, 10> c;
      for (size_t i = 0; i < 10; ++i) c[i] = cv.at(i).number();
      Quadric q = q_from(c);
      if (inside_negative(v)) q = q.negated();
      n = with(n, quadric_node(q, glm::dmat4(1.0)));
    } else {
      v["type"].fail("unknown object type \"" + type + "\"");
    }
    return n;
  }

  /// An expression object's tape, positive inside: from "formula" (with "define"s) or a fidget .vm
  /// "file". "inside" says the formula's convention: "positive" (barcast's; the default for
  /// formulas) or "negative" (libfive's and fidget's; the default for .vm files).
  expr::Tape expression_of(const Value& v) const {
    if (v.has("formula") == v.has("file")) v.fail("give either \"formula\" or \"file\" (a fidget .vm)");
    if (v.has("file") && v.has("define")) v["define"].fail("only with \"formula\"");
    const bool negative = v.has("inside") ? inside_negative(v) : v.has("file");
    expr::Tape t;
    if (v.has("file")) {
      try {
        t = expr::read_vm(resolve(v["file"].string()));
      } catch (const Error& e) {
        v["file"].fail(e.what());
      }
    } else {
      std::vector<std::pair<std::string, std::string>> defines;
      if (v.has("define")) defines = ordered_defines(v["define"]);
      const Value f = v["formula"];
      t = expr::parse(f.string(), defines, source + ": " + f.path());
    }
    return negative ? expr::negated(t) : t;
  }

  /// "define": {"name": "formula", ...} in an order where every name comes after the names its
  /// formula uses (JSON objects have no order); a cycle is an error naming it.
  std::vector<std::pair<std::string, std::string>> ordered_defines(const Value& d) const {
    if (!d.raw().is_object()) d.fail("expected an object {\"name\": \"formula\", ...}");
    std::map<std::string, std::string> todo;
    for (auto it = d.raw().begin(); it != d.raw().end(); ++it) {
      const Value item(it.value(), d.path() + "." + it.key(), source);
      todo[it.key()] = item.string();
    }
    auto uses = [&](const std::string& formula, const std::string& name) {
      for (size_t at = formula.find(name); at != std::string::npos; at = formula.find(name, at + 1)) {
        auto word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
        const bool left = at == 0 || !word(formula[at - 1]);
        const bool right = at + name.size() >= formula.size() || !word(formula[at + name.size()]);
        if (left && right) return true;
      }
      return false;
    };
    std::vector<std::pair<std::string, std::string>> ordered;
    while (!todo.empty()) {
      bool progress = false;
      for (auto it = todo.begin(); it != todo.end();) {
        bool ready = true;
        for (const auto& [other, formula] : todo)
          if (other != it->first && uses(it->second, other)) ready = false;
        if (uses(it->second, it->first)) d[it->first.c_str()].fail("refers to itself");
        if (ready) {
          ordered.emplace_back(it->first, it->second);
          it = todo.erase(it);
          progress = true;
        } else {
          ++it;
        }
      }
      if (!progress) {
        std::string names;
        for (const auto& [name, formula] : todo) names += (names.empty() ? "" : ", ") + name;
        d.fail("the definitions " + names + " refer to each other in a cycle");
      }
    }
    return ordered;
  }

  static bool inside_negative(const Value& v) {
    if (!v.has("inside")) return false;
    std::string s = v["inside"].string();
    if (s == "positive") return false;
    if (s == "negative") return true;
    v["inside"].fail("expected \"positive\" or \"negative\"");
  }

  // Node `shape` placed under the user's transform/material/id carried by `outer`.
  static Node with(const Node& outer, Node shape) {
    shape.to_parent = outer.to_parent * shape.to_parent;
    shape.texture_frame = outer.texture_frame;
    shape.material = outer.material;
    shape.id = outer.id;
    shape.where = outer.where;
    return shape;
  }
  // a and b, both placed by `place`: the placement moves to the intersection, so the capped
  // primitive's frame (where textures are mapped) is its own, as for the uncapped ones.
  static Node capped(Node a, Node b, const glm::dmat4& place) {
    Node n;
    n.kind = NodeKind::Intersection;
    a.to_parent = b.to_parent = glm::dmat4(1.0);
    n.children = {std::move(a), std::move(b)};
    n.to_parent = place;
    return n;
  }

  // Quadric-valued node for the base and supports of freeforms: any quadric primitive, flattened to
  // one quadric in the freeform's frame.
  Quadric quadric_of(const Value& v) {
    Node n = object(v);
    if (n.kind != NodeKind::Quadric)
      v.fail("expected a single quadric (sphere, ellipsoid, uncapped cylinder or cone, paraboloid, hyperboloid, half_space, quadric)");
    for (const char* key : {"material", "id"})
      if (v.has(key)) v[key].fail("has no effect here: a freeform's base and supports are parts of one surface");
    return n.quadric.mapped(glm::inverse(n.to_parent));
  }

  /// A top-level {"type": "fog", ...}: a fog volume composited over the surfaces.
  Volume fog(const Value& v) {
    v.expect_object({"type", "name", "file", "grid", "color_grid", "emission_grid", "expression", "bounds", "voxels",
                     "absorb", "scatter", "emission", "phase", "step", "shadow_step", "cutoff", "transform"});
    const double cutoff = v.has("cutoff") ? v["cutoff"].number() : 0.005;
    if (cutoff < 0) v["cutoff"].fail("expected a number >= 0");
    Volume fog;
    if (v.has("expression") == v.has("file")) v.fail("give either \"file\" (a .vdb) or \"expression\" (a density formula)");
    if (v.has("expression")) {
      // Hypertexture: the formula's positive values are the density, sampled over "bounds".
      for (const char* key : {"grid", "color_grid", "emission_grid"})
        if (v.has(key)) v[key].fail("only with \"file\"");
      const Value e = v["expression"];
      e.expect_object({"formula", "define", "file", "inside"});
      DensitySampling sampling;
      if (v.has("bounds")) {
        const Value b = v["bounds"];
        if (!b.raw().is_array() || b.size() != 2) b.fail("expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]");
        sampling.lo = b.at(0).vec3(), sampling.hi = b.at(1).vec3();
        if (!glm::all(glm::lessThan(sampling.lo, sampling.hi))) b.fail("expected each min below its max");
      }
      if (v.has("voxels")) sampling.voxels = v["voxels"].integer(2, 4096);
      // Every error below already names the scene and the JSON path.
      const std::string where = source + ": " + e.path();
      fog = fog_volume_of(sample_density(expression_of(e), sampling, where), where, cutoff);
    } else {
      for (const char* key : {"bounds", "voxels"})
        if (v.has(key)) v[key].fail("only with \"expression\"");
      try {
        fog = load_fog_volume(resolve(v["file"].string()), v.has("grid") ? v["grid"].string() : "", cutoff,
                              v.has("color_grid") ? v["color_grid"].string() : "",
                              v.has("emission_grid") ? v["emission_grid"].string() : "");
      } catch (const Error& err) {
        v["file"].fail(err.what());
      }
    }
    // Coefficients per voxel: one number for all channels, or [r, g, b].
    auto coefficients = [&](const char* key, glm::dvec3& out) {
      if (!v.has(key)) return;
      Value c = v[key];
      out = c.raw().is_number() ? glm::dvec3(c.number()) : c.color();
      if (glm::any(glm::lessThan(out, glm::dvec3(0)))) c.fail("expected coefficients >= 0");
    };
    coefficients("absorb", fog.absorb);
    coefficients("scatter", fog.scatter);
    if (v.has("emission")) fog.emission_color = v["emission"].color();
    if (v.has("phase")) {
      fog.phase_g = v["phase"].number();
      if (!(std::fabs(fog.phase_g) < 1)) v["phase"].fail("expected a Henyey-Greenstein asymmetry in (-1, 1)");
    }
    for (auto [key, out] : {std::pair{"step", &fog.step}, {"shadow_step", &fog.shadow_step}}) {
      if (!v.has(key)) continue;
      *out = v[key].number();
      if (!(*out > 0)) v[key].fail("expected a positive number of voxels");
    }
    if (v.has("transform")) fog.to_world = parse_transform(v["transform"]);
    fog.where = v.path();
    return fog;
  }

  /// An object, displaced when it says so.
  Node object(const Value& v) { return displaced(v, shape(v)); }

  /// "displace": {"texture": name, "amplitude": a}: F + a T(X), T an expression or float grid
  /// texture mapped linearly in the object's frame. The sum is a tape instruction of its own
  /// (Op::Add), so bar tests bound the displacement with the formula's intervals or the grid's tree
  /// and stay conservative.
  Node displaced(const Value& v, Node n) {
    if (!v.has("displace")) return n;
    const Value d = v["displace"];
    d.expect_object({"texture", "amplitude"});
    const Value tv = d["texture"];
    auto it = textures.find(tv.string());
    if (it == textures.end()) tv.fail("unknown texture \"" + tv.string() + "\"");
    const Texture& t = (*texture_list)[size_t(it->second)];
    if (t.kind != Texture::Kind::Expression && t.kind != Texture::Kind::FloatGrid)
      tv.fail("a displacement needs an expression or float grid texture (their interval and tree bounds bound the "
              "displaced surface)");
    if (t.mapping.kind != Mapping::Kind::Linear && t.mapping.kind != Mapping::Kind::Planar)
      tv.fail("a displacement maps its texture linearly (mapping \"linear\" or \"planar\")");
    Node out;
    out.kind = NodeKind::Displace;
    out.a0 = d["amplitude"].number();
    // The displaced node takes the object's place, material, id and texture frame.
    out.to_parent = n.to_parent, out.material = n.material, out.id = n.id, out.where = n.where;
    out.texture_frame = n.texture_frame;
    n.to_parent = n.texture_frame = glm::dmat4(1.0);
    n.material = -1, n.id = 0;
    Node leaf;
    if (t.kind == Texture::Kind::Expression) {
      leaf.kind = NodeKind::Expression;
      leaf.expression = t.expression;
    } else {
      // The grid's values themselves (a density object with iso 0: F = value), bounded by its tree.
      leaf.kind = NodeKind::Grid;
      leaf.grid = std::make_shared<const GridObject>(t.float_grid, GridObject::Kind::Density, 0.0, t.where);
    }
    leaf.to_parent = out.texture_frame * glm::inverse(t.mapping.object_to_mapping);
    leaf.where = d.path();
    out.children = {std::move(n), std::move(leaf)};
    return out;
  }

  Node shape(const Value& v) {
    if (!v.raw().is_object()) v.fail("expected an object");
    std::string type = v["type"].string();
    if (type == "fog") v["type"].fail("fog volumes are composited over the surfaces, not combined with them: list them in the scene's \"objects\" only");
    Node n;
    auto children = [&](size_t min) {
      Value c = v["children"];
      c.array(min);
      for (size_t i = 0; i < c.size(); ++i) n.children.push_back(object(c.at(i)));
    };
    if (type == "union" || type == "group" || type == "intersection") {
      common(v, n, {"children"});
      n.kind = type == "intersection" ? NodeKind::Intersection : NodeKind::Union;
      children(1);
    } else if (type == "difference") {
      common(v, n, {"children"});
      n.kind = NodeKind::Difference;
      children(2);
    } else if (type == "complement") {
      common(v, n, {"child"});
      n.kind = NodeKind::Complement;
      n.children.push_back(object(v["child"]));
    } else if (type == "r_union" || type == "r_intersection" || type == "r_difference") {
      common(v, n, {"children", "alpha"});
      n.kind = type == "r_union" ? NodeKind::RUnion : type == "r_intersection" ? NodeKind::RIntersection : NodeKind::RDifference;
      n.alpha = v.has("alpha") ? v["alpha"].in_range(-0.999, 1.0) : 0.0;
      children(2);
    } else if (type == "blend_union") {
      common(v, n, {"children", "a0", "a1", "a2"});
      n.kind = NodeKind::BlendUnion;
      n.a0 = v["a0"].number();
      n.a1 = v["a1"].positive();
      n.a2 = v["a2"].positive();
      children(2);
    } else if (type == "freeform") {
      common(v, n, {"base", "perturbations"});
      n.kind = NodeKind::Freeform;
      n.freeform.base = quadric_of(v["base"]);
      Value ps = v["perturbations"];
      ps.array();
      for (size_t i = 0; i < ps.size(); ++i) {
        Value p = ps.at(i);
        p.expect_object({"weight", "support"});
        n.freeform.perturbations.push_back({p["weight"].number(), quadric_of(p["support"])});
      }
    } else if (type == "levelset") {
      common(v, n, {"file", "grid", "isovalue"});
      n.kind = NodeKind::Grid;
      const std::string file = resolve(v["file"].string());
      const std::string grid = v.has("grid") ? v["grid"].string() : "";
      const double iso = v.has("isovalue") ? v["isovalue"].number() : 0.0;
      auto& slot = grids[{file, grid, iso}];
      if (!slot) {
        try {
          slot = load_level_set(file, grid, iso);
        } catch (const Error& e) {
          v["file"].fail(e.what());
        }
      }
      n.grid = slot;
    } else if (type == "height_grid") {
      common(v, n, {"file", "size", "height", "base", "floor"});
      n.kind = NodeKind::HeightGrid;
      HeightGrid::Placement place;
      const Value size = v["size"];
      if (!size.raw().is_array() || size.size() != 2) size.fail("expected [size_x, size_z]: the footprint along x and z");
      place.size_x = size.at(0).positive(), place.size_z = size.at(1).positive();
      if (v.has("height")) place.scale = v["height"].number();
      if (v.has("base")) place.base = v["base"].number();
      if (v.has("floor")) place.floor = v["floor"].number();
      try {
        n.height_grid = HeightGrid::read(resolve(v["file"].string()), place);
      } catch (const Error& e) {
        v["file"].fail(e.what());
      }
    } else if (type == "expression") {
      common(v, n, {"formula", "define", "file", "inside"});
      n.kind = NodeKind::Expression;
      n.expression = std::make_shared<const expr::Tape>(expression_of(v));
      expr::lower(n);
    } else if (type == "polynomial") {
      common(v, n, {"terms", "inside"});
      Value ts = v["terms"];
      ts.array(1);
      std::vector<Monomial> terms;
      for (size_t i = 0; i < ts.size(); ++i) {
        Value t = ts.at(i);
        if (!t.raw().is_array() || t.size() != 4) t.fail("expected [coefficient, i, j, k] for coefficient * x^i y^j z^k");
        terms.push_back({t.at(0).number(), t.at(1).integer(0, 24), t.at(2).integer(0, 24), t.at(3).integer(0, 24)});
        if (terms.back().i + terms.back().j + terms.back().k > Polynomial::kMaxDegree)
          t.fail("degree above " + std::to_string(Polynomial::kMaxDegree));
      }
      n.kind = NodeKind::Polynomial;
      n.polynomial = Polynomial::from_terms(terms);
      if (inside_negative(v)) n.polynomial = n.polynomial.negated();
    } else {
      return primitive(v, type);
    }
    return n;
  }
};

Camera parse_camera(const Value& v) {
  v.expect_object({"type", "position", "look_at", "up", "fov", "focal", "aperture", "height", "near", "far"});
  Camera c;
  std::string type = v.has("type") ? v["type"].string() : "perspective";
  if (type == "perspective") {
    c.type = Camera::Type::Perspective;
    if (v.has("height")) v["height"].fail("\"height\" is for orthographic cameras");
  } else if (type == "orthographic") {
    c.type = Camera::Type::Orthographic;
    if (v.has("fov") || v.has("focal")) v.fail("orthographic cameras take \"height\", not fov/focal");
    c.height = v.has("height") ? v["height"].positive() : 2.0;
  } else {
    v["type"].fail("expected \"perspective\" or \"orthographic\"");
  }
  if (v.has("position")) c.position = v["position"].vec3();
  if (v.has("look_at")) c.look_at = v["look_at"].vec3();
  if (v.has("up")) c.up = v["up"].direction();
  if (glm::length(c.look_at - c.position) == 0) v.fail("\"look_at\" must differ from \"position\"");
  if (glm::length(glm::cross(glm::normalize(c.look_at - c.position), c.up)) < 1e-9)
    v.fail("\"up\" is parallel to the view direction");
  if (v.has("fov") && v.has("focal")) v.fail("give either \"fov\" or \"focal\" (+ \"aperture\"), not both");
  if (v.has("aperture") && !v.has("focal")) v["aperture"].fail("needs \"focal\" (aperture is the film width)");
  if (v.has("fov")) c.fov_y = v["fov"].in_range(1e-3, 179);
  if (v.has("focal")) {
    c.focal = v["focal"].positive();
    if (v.has("aperture")) c.aperture = v["aperture"].positive();
  }
  if (v.has("near")) c.near = c.type == Camera::Type::Perspective ? v["near"].positive() : v["near"].nonnegative();
  if (v.has("far")) c.far = v["far"].positive();
  if (!(c.far > c.near)) v.fail("\"far\" must be greater than \"near\"");
  return c;
}

}  // namespace

Scene parse_scene(const json& doc, const std::string& source) {
  Value root(doc, "(root)", source);
  root.expect_object({"barcast", "image", "tolerance", "background", "ambient_light", "camera", "textures", "materials",
                      "lights", "objects", "description"});
  Scene s;
  if (root.has("barcast")) {
    int version = root["barcast"].integer(0, 1 << 20);
    if (version != 1) root["barcast"].fail("unsupported format version " + std::to_string(version) + " (this barcast reads 1)");
  }
  if (root.has("image")) {
    Value im = root["image"];
    im.expect_object({"width", "height"});
    if (im.has("width")) s.width = im["width"].integer(1, 1 << 15);
    if (im.has("height")) s.height = im["height"].integer(1, 1 << 15);
  }
  if (root.has("tolerance")) s.tolerance = root["tolerance"].positive();
  if (root.has("background")) s.background = root["background"].color();
  if (root.has("ambient_light")) s.ambient_light = root["ambient_light"].color();
  if (root.has("camera")) s.camera = parse_camera(root["camera"]);
  Parser p{source, {}};
  p.material_list = &s.materials;
  p.texture_list = &s.textures;
  s.materials.push_back(Material{"default"});
  p.materials["default"] = 0;
  if (root.has("textures")) {
    TextureJsonContext ctx{[&](const std::string& f) { return p.resolve(f); }, parse_transform,
                           [&](const Value& e) { return p.expression_of(e); }, [&](const Value& o) { return p.object(o); }};
    parse_textures(root["textures"], ctx, s.textures, p.textures);
  }
  if (root.has("materials")) {
    Value ms = root["materials"];
    if (!ms.raw().is_object()) ms.fail("expected an object of named materials");
    for (auto it = ms.raw().begin(); it != ms.raw().end(); ++it) {
      Value m(it.value(), ms.path() + "." + it.key(), source);
      m.expect_object({"color", "ambient", "diffuse", "specular", "shininess", "opacity", "emission", "textures"});
      Material mat{it.key()};
      if (m.has("color")) mat.color = m["color"].color();
      if (m.has("ambient")) mat.ambient = m["ambient"].nonnegative();
      if (m.has("diffuse")) mat.diffuse = m["diffuse"].nonnegative();
      if (m.has("specular")) mat.specular = m["specular"].nonnegative();
      if (m.has("shininess")) mat.shininess = m["shininess"].positive();
      if (m.has("opacity")) mat.opacity = m["opacity"].in_range(0, 1);
      if (m.has("emission")) mat.emission = m["emission"].color();
      if (m.has("textures")) parse_bindings(m["textures"], p.textures, mat.textures);
      if (it.key() == "default") {
        s.materials[0] = mat;
      } else {
        p.materials[it.key()] = int(s.materials.size());
        s.materials.push_back(mat);
      }
    }
  }
  if (root.has("lights")) {
    Value ls = root["lights"];
    ls.array();
    for (size_t i = 0; i < ls.size(); ++i) {
      Value l = ls.at(i);
      l.expect_object({"type", "direction", "position", "color", "intensity"});
      Light light;
      std::string type = l["type"].string();
      if (type == "directional") {
        light.type = Light::Type::Directional;
        light.direction = l["direction"].direction();
        if (l.has("position")) l["position"].fail("directional lights have a direction, not a position");
      } else if (type == "point") {
        light.type = Light::Type::Point;
        light.position = l["position"].vec3();
        if (l.has("direction")) l["direction"].fail("point lights have a position, not a direction");
      } else {
        l["type"].fail("expected \"directional\" or \"point\"");
      }
      if (l.has("color")) light.color = l["color"].color();
      if (l.has("intensity")) light.intensity = l["intensity"].nonnegative();
      s.lights.push_back(light);
    }
  } else {
    s.lights.push_back(Light{});
  }
  Value objs = root["objects"];
  objs.array(1);
  s.root.kind = NodeKind::Union;
  for (size_t i = 0; i < objs.size(); ++i) {
    Value o = objs.at(i);
    if (o.raw().is_object() && o.has("type") && o["type"].raw().is_string() && o["type"].string() == "fog")
      s.volumes.push_back(p.fog(o));
    else
      s.root.children.push_back(p.object(o));
  }
  // Ids tell objects apart in the id AOV: a default (index + 1) must not fall on an id given
  // explicitly anywhere, nor may two nodes be given the same one.
  std::map<int, std::string> taken;
  std::function<void(const Node&)> collect = [&](const Node& n) {
    if (n.id > 0) {
      auto [it, fresh] = taken.emplace(n.id, n.where);
      if (!fresh && it->second != n.where)
        throw Error(source + ": " + n.where + ".id: " + std::to_string(n.id) + " is already the id of " + it->second);
    }
    for (const Node& c : n.children) collect(c);
  };
  for (const Node& n : s.root.children) collect(n);
  for (size_t i = 0; i < s.root.children.size(); ++i) {
    Node& n = s.root.children[i];
    if (n.id != 0) continue;
    n.id = int(i) + 1;
    if (auto it = taken.find(n.id); it != taken.end())
      throw Error(source + ": " + n.where + ": its default id " + std::to_string(n.id) + " is the id of " + it->second +
                  "; give it an id of its own");
  }
  return s;
}

Scene load_scene(const std::string& path) {
  const json doc = read_json_file(path);
  return parse_scene(doc, path);
}

}  // namespace barcast
