#include "json_file.h"

#include <fstream>

#include "error.h"

namespace barcast {

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open file");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    // nlohmann says "[json.exception.parse_error.101] parse error at line 3, column 5: ...".
    const std::string what = e.what();
    const size_t at = what.find("parse error");
    throw Error(path + ": " + (at == std::string::npos ? what : what.substr(at)));
  }
}

}  // namespace barcast
