#pragma once
/// Reading a JSON document from a file with barcast's error messages (scenes, batch manifests).
#include <string>

#include <nlohmann/json.hpp>

namespace barcast {

/// The document in `path`. Throws barcast::Error "PATH: cannot open file" or "PATH: parse error at
/// line L, column C: ..." (nlohmann's words without its exception tag).
nlohmann::json read_json_file(const std::string& path);

}  // namespace barcast
