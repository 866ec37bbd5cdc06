#pragma once
/// Reading scenes from JSON (format: docs/scene-format.md).
///
/// Every error is a barcast::Error naming the file and the JSON path of the offending value, e.g.
/// "scene.json: (root).objects[3].radius: expected a positive number". Unknown fields are errors too, so a
/// typo never silently falls back to a default.
#include <string>

#include <nlohmann/json.hpp>

#include "scene.h"

namespace barcast {

Scene load_scene(const std::string& path);
/// `source` names the document in messages.
Scene parse_scene(const nlohmann::json& doc, const std::string& source);

}  // namespace barcast
