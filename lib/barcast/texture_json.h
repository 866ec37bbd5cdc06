#pragma once
/// Reading textures from scene JSON (docs/scene-format.md, "textures"): the root's "textures" object
/// of named textures, and the "textures" bindings of materials and objects. Internal to scene_json.
///
/// Textures refer to each other by name (tint, inside, outside); unknown names and reference cycles
/// are errors naming the JSON path. Files are read here (VDB grids) or checked when a frame opens
/// them (images, texture_shader.h), so a missing file is an error before anything is written.
#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <glm/mat4x4.hpp>

#include "expr_tape.h"
#include "json_value.h"
#include "node.h"
#include "texture.h"

namespace barcast::detail {

/// What texture parsing borrows from the scene parser.
struct TextureJsonContext {
  std::function<std::string(const std::string&)> resolve;  ///< a file named in the scene, as a path
  std::function<glm::dmat4(const Value&)> transform;        ///< a "transform" object
  std::function<expr::Tape(const Value&)> expression;       ///< {"formula", "define"} or {"file"}
  std::function<Node(const Value&)> object;                 ///< a scene object
};

/// The root's "textures": appends them to `out` and their names to `names`.
void parse_textures(const Value& v, const TextureJsonContext& ctx, std::vector<Texture>& out,
                    std::map<std::string, int>& names);

/// {"color": "name", "opacity": {"texture": "name", "scale": s, "offset": o}, ...}
void parse_bindings(const Value& v, const std::map<std::string, int>& names,
                    std::array<TextureBinding, kPropertyCount>& out);

}  // namespace barcast::detail
