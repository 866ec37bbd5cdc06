#pragma once
/// File names as barcast reads them: formats are chosen by extension, whatever its case.
#include <filesystem>
#include <string>

namespace barcast {

/// The extension of `path` with its dot, in lower case (".EXR" and ".exr" are the same format);
/// empty when there is none.
inline std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace barcast
