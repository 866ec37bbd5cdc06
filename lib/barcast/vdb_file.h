#pragma once
/// Reading .vdb files: what they hold, from metadata alone, and the grids a scene asks for, checked.
///
/// Every failure throws barcast::Error with a complete message naming the file and, where there is
/// one, the grid: missing or unreadable file, not a VDB file, truncated file, unknown grid (the
/// message lists the grids the file has), wrong value type, frustum transform, empty grid,
/// non-finite values. OpenVDB's own exceptions never escape.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>
#include <nlohmann/json_fwd.hpp>
#include <openvdb/openvdb.h>

namespace barcast {

/// Inclusive box of voxel centres in index space.
struct VdbIndexBox {
  glm::ivec3 min{0}, max{0};
};

/// Box in world space.
struct VdbWorldBox {
  glm::dvec3 min{0.0}, max{0.0};
};

/// What a .vdb file says about one grid.
struct VdbGridInfo {
  /// As stored. Names need not be unique: the k-th repeat (k >= 1, in file order) of a name is
  /// addressed as "name[k]" by read_float_grid / read_vec3_grid.
  std::string name;
  std::string grid_class;      ///< "level set", "fog volume", "staggered" or "unknown"
  std::string value_type;      ///< OpenVDB's name: "float", "double", "vec3s", "int32", "bool", ...
  glm::dvec3 voxel_size{1.0};  ///< world length of a voxel's edges along index x, y, z (at the origin for frustums)
  bool linear_transform = true;  ///< affine index-to-world map; false for frustums, which barcast cannot render
  bool uniform_voxels = true;    ///< cubic voxels (the same scale on every axis)
  std::string transform_type;    ///< OpenVDB's map type: "UniformScaleMap", "ScaleTranslateMap", "AffineMap", "NonlinearFrustumMap", ...
  /// Active voxels and tiles (file_bbox_min / file_bbox_max); absent if the grid has no active
  /// values or the file carries no statistics.
  std::optional<VdbIndexBox> index_bbox;
  /// The world box of the 8 corners of the index box's voxel cells (index_bbox.min - 0.5 to
  /// index_bbox.max + 0.5, transformed): exact for affine transforms, an estimate for frustums.
  std::optional<VdbWorldBox> world_bbox;
  std::optional<std::uint64_t> active_voxel_count;  ///< file_voxel_count (an active tile counts all its voxels)
  std::optional<std::uint64_t> memory_bytes;        ///< file_mem_bytes: the grid's size in memory when it was written
  /// The tree's background value as text ("0.3", "[0, 0, 0]"); only when the tree was read
  /// (never from read_vdb_info).
  std::optional<std::string> background;
  /// Every other metadata item as text (file_compression, creator, vector_type, ...).
  std::map<std::string, std::string> metadata;
};

/// The grids of a .vdb file, in OpenVDB's order (by name, repeats in file order), from the grids'
/// metadata and transforms alone: no voxel or tree data is read.
std::vector<VdbGridInfo> read_vdb_info(const std::string& path);

/// The info of a grid in memory. With `tree_loaded` the counts, boxes, memory and background
/// come from its tree; without, from its file_* metadata (as read_vdb_info does).
VdbGridInfo grid_info(const openvdb::GridBase& grid, bool tree_loaded);

/// Loads the named float grid ("" : the first float grid in the file) after checking from the
/// file's metadata that it exists and holds floats, and checks the loaded grid: affine transform,
/// not empty (active voxels or tiles), every value (active, inactive, tiles, background) finite.
openvdb::FloatGrid::Ptr read_float_grid(const std::string& path, const std::string& name);

/// As read_float_grid, for a vec3s grid ("" : the first vec3s grid); every component must be finite.
openvdb::Vec3SGrid::Ptr read_vec3_grid(const std::string& path, const std::string& name);

/// A JSON array with one object per grid: name, class, value_type, voxel_size [x,y,z],
/// linear_transform, uniform_voxels, transform_type, index_bbox and world_bbox ({"min", "max"} or
/// null), active_voxel_count and memory_bytes (null when unknown), background (if known),
/// metadata (an object of strings).
nlohmann::json info_json(const std::vector<VdbGridInfo>& grids);

/// A terse table, one row per grid (name, class, type, active voxels, voxel size, boxes, memory),
/// then one line per grid with a frustum transform or metadata beyond file_compression. Ends with
/// a newline.
std::string format_info(const std::string& path, const std::vector<VdbGridInfo>& grids);

}  // namespace barcast
