#include "vdb_file.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <new>
#include <sstream>

#include <nlohmann/json.hpp>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/tree/NodeManager.h>
#include <tbb/parallel_reduce.h>

#include "error.h"

namespace barcast {
namespace {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

std::string quoted(const std::string& name) { return "'" + name + "'"; }

/// OpenVDB's messages can carry bytes read from a corrupt file: keep them printable and short.
std::string clean(const std::string& text) {
  std::string out;
  for (char ch : text) {
    unsigned char u = static_cast<unsigned char>(ch);
    char c = (u < 32 || u >= 127) ? ' ' : ch;
    if (c == ' ' && !out.empty() && out.back() == ' ') continue;
    out += c;
    if (out.size() >= 300) {
      out += "...";
      break;
    }
  }
  return out;
}

/// Rethrows the exception in flight as a barcast::Error prefixed with `prefix` ("file: what failed").
[[noreturn]] void rethrow_as_error(const std::string& prefix) {
  try {
    throw;
  } catch (const Error&) {
    throw;
  } catch (const openvdb::Exception& e) {
    throw Error(prefix + " (OpenVDB: " + clean(e.what()) + ")");
  } catch (const std::bad_alloc&) {
    throw Error(prefix + " (out of memory: the file is corrupt or too large)");
  } catch (const std::exception& e) {
    throw Error(prefix + " (" + clean(e.what()) + ")");
  }
}

/// Archive's header reader, which OpenVDB keeps protected.
class HeaderReader : public openvdb::io::Archive {
 public:
  bool read_header(std::istream& is) { return readHeader(is); }
  bool has_grid_offsets() const { return inputHasGridOffsets(); }
};

/// The file exists, is a VDB file, and its header and every grid it lists lie within it.
/// OpenVDB's reader trusts the lengths and offsets it reads: on a truncated file it reads past the
/// end and acts on garbage (string lengths read from nothing, gigabytes of allocations). This pass
/// walks the header, the file metadata and the grid descriptors with every length checked against
/// the file's size, and leaves the parsing of each descriptor to OpenVDB once it is known to fit.
void check_file_structure(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) throw Error(path + ": no such file");
  if (fs::is_directory(st)) throw Error(path + ": is a directory, not a .vdb file");
  std::ifstream is(path, std::ios::binary);
  if (!is) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
  const std::uint64_t size = fs::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read its size (" + ec.message() + ")");
  if (size < 8) throw Error(path + ": not a VDB file (" + std::to_string(size) + " bytes)");

  HeaderReader header;
  try {
    header.read_header(is);
  } catch (const openvdb::IoError&) {
    throw Error(path + ": not a VDB file (no VDB magic number)");
  } catch (...) {
    rethrow_as_error(path + ": not a readable VDB file");
  }
  if (!is) throw Error(path + ": truncated VDB file (the header is incomplete)");
  if (!header.has_grid_offsets()) return;  // old streamed layout: no offsets to check

  auto truncated = [&](const std::string& what) { return Error(path + ": truncated VDB file (" + what + " is incomplete)"); };
  auto pos = [&]() { return std::uint64_t(std::int64_t(is.tellg())); };
  auto need = [&](std::uint64_t n, const std::string& what) {
    if (!is || pos() > size || n > size - pos()) throw truncated(what);
  };
  auto read_u32 = [&](const std::string& what) {
    need(4, what);
    std::uint32_t v = 0;
    is.read(reinterpret_cast<char*>(&v), 4);
    if (!is) throw truncated(what);
    return v;
  };
  auto skip = [&](std::uint64_t n, const std::string& what) {
    need(n, what);
    is.seekg(std::streamoff(n), std::ios::cur);
  };
  auto read_string = [&](const std::string& what) {
    std::uint32_t n = read_u32(what);
    need(n, what);
    std::string s(n, ' ');
    if (n) is.read(s.data(), n);
    return s;
  };

  // File metadata: a count, then per item its name, type name and a sized value.
  const std::string file_meta = "the file metadata";
  for (std::uint32_t i = 0, n = read_u32(file_meta); i < n; ++i) {
    skip(read_u32(file_meta), file_meta);
    skip(read_u32(file_meta), file_meta);
    skip(read_u32(file_meta), file_meta);
  }
  const std::uint32_t count = read_u32("the grid count");
  try {
    openvdb::io::setVersion(is, header.libraryVersion(), header.fileVersion());
    for (std::uint32_t i = 0; i < count; ++i) {
      // Each description needs at least 32 bytes, so a corrupt count ends this loop soon enough.
      const std::string what = "the description of grid " + std::to_string(i + 1) + " of " + std::to_string(count);
      const std::uint64_t start = pos();
      const std::string grid = quoted(clean(openvdb::io::GridDescriptor::stripSuffix(read_string(what))));
      skip(read_u32(what), what);  // grid type
      if (header.fileVersion() >= openvdb::OPENVDB_FILE_VERSION_GRID_INSTANCING) skip(read_u32(what), what);  // instance parent
      need(3 * sizeof(std::int64_t), what);  // grid, block and end offsets
      is.seekg(std::streamoff(start));
      openvdb::io::GridDescriptor gd;
      gd.read(is);  // now known to lie within the file
      if (!is) throw truncated(what);
      const std::int64_t here = std::int64_t(is.tellg());
      if (gd.getGridPos() < here || gd.getBlockPos() < gd.getGridPos() || gd.getEndPos() < gd.getBlockPos())
        throw Error(path + ": corrupt VDB file (grid " + grid + " has inconsistent offsets)");
      if (std::uint64_t(gd.getEndPos()) > size)
        throw Error(path + ": truncated VDB file (grid " + grid + " ends at byte " + std::to_string(gd.getEndPos()) +
                    " but the file has " + std::to_string(size) + " bytes)");
      is.seekg(std::streamoff(gd.getEndPos()));
      if (!is) throw truncated(what);
    }
  } catch (...) {
    rethrow_as_error(path + ": not a readable VDB file");
  }
}

/// An open, checked file.
struct OpenFile {
  explicit OpenFile(const std::string& path) : file(path) {
    init_openvdb();
    check_file_structure(path);
    try {
      file.open(/*delayLoad=*/false);  // read what is asked for at once, so errors surface here
    } catch (...) {
      rethrow_as_error(path + ": not a readable VDB file");
    }
  }
  openvdb::io::File file;
};

openvdb::GridPtrVec all_metadata(openvdb::io::File& file, const std::string& path) {
  try {
    openvdb::GridPtrVecPtr grids = file.readAllGridMetadata();
    return grids ? *grids : openvdb::GridPtrVec{};
  } catch (...) {
    rethrow_as_error(path + ": cannot read the grids' metadata");
  }
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string fmt(const glm::dvec3& v) { return "[" + fmt(v.x) + ", " + fmt(v.y) + ", " + fmt(v.z) + "]"; }
std::string fmt(const glm::ivec3& v) {
  return "[" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z) + "]";
}

/// "'density' (float, fog volume), 'v' (vec3s)": what the file has, for error messages.
std::string list_grids(const openvdb::GridPtrVec& grids) {
  if (grids.empty()) return "the file has no grids";
  std::string out = "the file has ";
  for (size_t i = 0; i < grids.size(); ++i) {
    const auto& g = *grids[i];
    if (i) out += ", ";
    out += quoted(g.getName()) + " (" + g.valueType();
    if (g.getGridClass() != openvdb::GRID_UNKNOWN) out += ", " + openvdb::GridBase::gridClassToString(g.getGridClass());
    out += ")";
  }
  return out;
}

/// The name that addresses grids[index] in OpenVDB: "name", or "name[k]" for the k-th repeat.
std::string unique_name(const openvdb::GridPtrVec& grids, size_t index) {
  int repeat = 0;
  for (size_t i = 0; i < index; ++i) repeat += grids[i]->getName() == grids[index]->getName();
  return repeat ? grids[index]->getName() + "[" + std::to_string(repeat) + "]" : grids[index]->getName();
}

/// Index into `grids` of the grid `name` addresses ("name" or "name[k]"), or -1.
long find_grid(const openvdb::GridPtrVec& grids, const std::string& name) {
  for (size_t i = 0; i < grids.size(); ++i)
    if (unique_name(grids, i) == name) return long(i);
  for (size_t i = 0; i < grids.size(); ++i)
    if (grids[i]->getName() == name) return long(i);
  return -1;
}

bool finite(float v) { return std::isfinite(v); }
bool finite(const openvdb::Vec3s& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

/// Parallel search of every value of a tree (leaf voxels, active or not, tiles at every level) for
/// a non-finite one; keeps the lexicographically smallest coordinate so the answer is deterministic.
template <typename TreeT>
struct NonFiniteSearch {
  using ValueT = typename TreeT::ValueType;
  bool found = false;
  openvdb::Coord at;
  openvdb::Index tile_dim = 1;  // 1: a voxel
  ValueT value{};

  NonFiniteSearch() = default;
  NonFiniteSearch(const NonFiniteSearch&, tbb::split) {}

  void note(const openvdb::Coord& c, openvdb::Index dim, const ValueT& v) {
    if (found && !(c < at)) return;
    found = true, at = c, tile_dim = dim, value = v;
  }
  void join(const NonFiniteSearch& other) {
    if (other.found) note(other.at, other.tile_dim, other.value);
  }
  template <typename NodeT>
  void operator()(const NodeT& node) {
    if constexpr (NodeT::LEVEL == 0) {
      // Offsets run in x, then y, then z order, so the first bad offset is the leaf's smallest coordinate.
      for (openvdb::Index i = 0; i < NodeT::SIZE; ++i) {
        if (!finite(node.getValue(i))) {
          note(node.offsetToGlobalCoord(i), 1, node.getValue(i));
          break;
        }
      }
    } else {
      for (auto it = node.cbeginValueAll(); it; ++it)
        if (!finite(*it)) note(it.getCoord(), NodeT::ChildNodeType::DIM, *it);
    }
  }
};

template <typename T>
std::string value_text(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// Checks a grid read from `path`: not empty, every value finite.
template <typename GridT>
void check_loaded_grid(const GridT& grid, const std::string& path, const std::string& name) {
  const std::string where = path + ": grid " + quoted(name);
  const auto& tree = grid.tree();
  if (!finite(tree.background()))
    throw Error(where + ": the background value is not finite (" + value_text(tree.background()) + ")");
  if (tree.empty()) throw Error(where + ": the grid is empty (no active voxels and no tiles)");
  NonFiniteSearch<typename GridT::TreeType> search;
  openvdb::tree::NodeManager<const typename GridT::TreeType> nodes(tree);
  nodes.reduceTopDown(search);
  if (search.found) {
    std::string what = search.tile_dim == 1 ? "at voxel " + value_text(search.at)
                                            : "in the tile of " + std::to_string(search.tile_dim) + "^3 voxels at " +
                                                  value_text(search.at);
    throw Error(where + ": non-finite value " + value_text(search.value) + " " + what);
  }
}

template <typename GridT>
typename GridT::Ptr read_grid(const std::string& path, const std::string& name, const char* expected) {
  OpenFile f(path);
  const openvdb::GridPtrVec grids = all_metadata(f.file, path);
  long index = -1;
  if (name.empty()) {
    for (size_t i = 0; i < grids.size() && index < 0; ++i)
      if (grids[i]->isType<GridT>()) index = long(i);
    if (index < 0) throw Error(path + ": no " + expected + " grid (" + list_grids(grids) + ")");
  } else {
    index = find_grid(grids, name);
    if (index < 0) throw Error(path + ": no grid named " + quoted(name) + " (" + list_grids(grids) + ")");
  }
  const openvdb::GridBase& meta = *grids[size_t(index)];
  const std::string id = unique_name(grids, size_t(index));
  const std::string where = path + ": grid " + quoted(id);
  if (!meta.isType<GridT>())
    throw Error(where + ": holds " + meta.valueType() + " values, expected " + expected);
  if (!meta.transform().isLinear())
    throw Error(where + ": has a " + meta.transform().mapType() +
                " (frustum) transform, which is not supported; only affine (linear) transforms are");
  typename GridT::Ptr grid;
  try {
    grid = openvdb::gridPtrCast<GridT>(f.file.readGrid(id));
    f.file.close();
  } catch (...) {
    rethrow_as_error(where + ": cannot be read");
  }
  if (!grid) throw Error(where + ": cannot be read as " + expected);
  check_loaded_grid(*grid, path, id);
  return grid;
}

std::string memory_text(std::uint64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = double(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) v /= 1024, ++u;
  if (u == 0) return std::to_string(bytes) + " B";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g %s", v, units[u]);
  return buf;
}

}  // namespace

VdbGridInfo grid_info(const openvdb::GridBase& grid, bool tree_loaded) {
  VdbGridInfo info;
  info.name = grid.getName();
  info.grid_class = openvdb::GridBase::gridClassToString(grid.getGridClass());
  info.value_type = grid.valueType();
  const openvdb::math::Transform& xf = grid.transform();
  const openvdb::Vec3d vs = xf.voxelSize();
  info.voxel_size = {vs[0], vs[1], vs[2]};
  info.linear_transform = xf.isLinear();
  info.uniform_voxels = xf.hasUniformScale();
  info.transform_type = xf.mapType();

  openvdb::CoordBBox bbox;  // empty
  if (tree_loaded) {
    bbox = grid.evalActiveVoxelBoundingBox();
    info.active_voxel_count = grid.activeVoxelCount();
    info.memory_bytes = grid.memUsage();
    if (openvdb::Metadata::Ptr bg = grid.baseTree().getBackgroundValue()) info.background = bg->str();
  } else {
    auto lo = grid.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MIN);
    auto hi = grid.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MAX);
    if (lo && hi) bbox = openvdb::CoordBBox(openvdb::Coord(lo->value()), openvdb::Coord(hi->value()));
    if (auto n = grid.getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_VOXEL_COUNT); n && n->value() >= 0)
      info.active_voxel_count = std::uint64_t(n->value());
    if (auto m = grid.getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_MEM_BYTES); m && m->value() >= 0)
      info.memory_bytes = std::uint64_t(m->value());
  }
  if (!bbox.empty()) {
    const openvdb::Coord &a = bbox.min(), &b = bbox.max();
    info.index_bbox = VdbIndexBox{{a.x(), a.y(), a.z()}, {b.x(), b.y(), b.z()}};
    VdbWorldBox w{glm::dvec3(INFINITY), glm::dvec3(-INFINITY)};
    for (int corner = 0; corner < 8; ++corner) {
      openvdb::Vec3d p((corner & 1 ? b.x() + 0.5 : a.x() - 0.5), (corner & 2 ? b.y() + 0.5 : a.y() - 0.5),
                       (corner & 4 ? b.z() + 0.5 : a.z() - 0.5));
      openvdb::Vec3d q = xf.indexToWorld(p);
      for (int i = 0; i < 3; ++i) w.min[i] = std::min(w.min[i], q[i]), w.max[i] = std::max(w.max[i], q[i]);
    }
    info.world_bbox = w;
  }

  for (auto it = grid.beginMeta(); it != grid.endMeta(); ++it) {
    const std::string& key = it->first;
    if (key == openvdb::GridBase::META_GRID_NAME || key == openvdb::GridBase::META_GRID_CLASS ||
        key == openvdb::GridBase::META_FILE_BBOX_MIN || key == openvdb::GridBase::META_FILE_BBOX_MAX ||
        key == openvdb::GridBase::META_FILE_VOXEL_COUNT || key == openvdb::GridBase::META_FILE_MEM_BYTES ||
        !it->second)
      continue;
    info.metadata[key] = clean(it->second->str());
  }
  return info;
}

std::vector<VdbGridInfo> read_vdb_info(const std::string& path) {
  OpenFile f(path);
  const openvdb::GridPtrVec grids = all_metadata(f.file, path);
  std::vector<VdbGridInfo> out;
  out.reserve(grids.size());
  for (const auto& g : grids) {
    try {
      out.push_back(grid_info(*g, /*tree_loaded=*/false));
    } catch (...) {
      rethrow_as_error(path + ": grid " + quoted(g->getName()) + ": cannot read its metadata");
    }
  }
  return out;
}

openvdb::FloatGrid::Ptr read_float_grid(const std::string& path, const std::string& name) {
  return read_grid<openvdb::FloatGrid>(path, name, "float");
}

openvdb::Vec3SGrid::Ptr read_vec3_grid(const std::string& path, const std::string& name) {
  return read_grid<openvdb::Vec3SGrid>(path, name, "vec3s");
}

nlohmann::json info_json(const std::vector<VdbGridInfo>& grids) {
  auto vec = [](const auto& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
  auto opt = [](const auto& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); };
  nlohmann::json out = nlohmann::json::array();
  for (const VdbGridInfo& g : grids) {
    nlohmann::json j = {{"name", g.name},
                        {"class", g.grid_class},
                        {"value_type", g.value_type},
                        {"voxel_size", vec(g.voxel_size)},
                        {"linear_transform", g.linear_transform},
                        {"uniform_voxels", g.uniform_voxels},
                        {"transform_type", g.transform_type},
                        {"index_bbox", nullptr},
                        {"world_bbox", nullptr},
                        {"active_voxel_count", opt(g.active_voxel_count)},
                        {"memory_bytes", opt(g.memory_bytes)},
                        {"metadata", g.metadata}};
    if (g.index_bbox) j["index_bbox"] = {{"min", vec(g.index_bbox->min)}, {"max", vec(g.index_bbox->max)}};
    if (g.world_bbox) j["world_bbox"] = {{"min", vec(g.world_bbox->min)}, {"max", vec(g.world_bbox->max)}};
    if (g.background) j["background"] = *g.background;
    out.push_back(std::move(j));
  }
  return out;
}

std::string format_info(const std::string& path, const std::vector<VdbGridInfo>& grids) {
  std::string out = path + ": ";
  if (grids.empty()) return out + "no grids\n";
  out += std::to_string(grids.size()) + (grids.size() == 1 ? " grid\n" : " grids\n");
  std::vector<std::vector<std::string>> rows = {
      {"name", "class", "type", "active voxels", "voxel size", "index bbox", "world bbox", "memory"}};
  for (const VdbGridInfo& g : grids) {
    const glm::dvec3& v = g.voxel_size;
    std::string size = g.uniform_voxels ? fmt(v.x) : fmt(v.x) + " x " + fmt(v.y) + " x " + fmt(v.z);
    std::string none = g.active_voxel_count && *g.active_voxel_count == 0 ? "empty" : "-";
    rows.push_back({g.name.empty() ? "''" : g.name, g.grid_class, g.value_type,
                    g.active_voxel_count ? std::to_string(*g.active_voxel_count) : "-", size,
                    g.index_bbox ? fmt(g.index_bbox->min) + " .. " + fmt(g.index_bbox->max) : none,
                    g.world_bbox ? fmt(g.world_bbox->min) + " .. " + fmt(g.world_bbox->max) : none,
                    g.memory_bytes ? memory_text(*g.memory_bytes) : "-"});
  }
  std::vector<size_t> width(rows[0].size(), 0);
  for (const auto& r : rows)
    for (size_t c = 0; c < r.size(); ++c) width[c] = std::max(width[c], r[c].size());
  for (const auto& r : rows) {
    std::string line = " ";
    for (size_t c = 0; c < r.size(); ++c) {
      line += " " + r[c];
      if (c + 1 < r.size()) line += std::string(width[c] - r[c].size() + 1, ' ');
    }
    out += line + "\n";
  }
  for (const VdbGridInfo& g : grids) {
    const std::string label = "  " + (g.name.empty() ? std::string("''") : g.name) + ": ";
    if (!g.linear_transform)
      out += label + g.transform_type + " (frustum) transform: not supported by barcast, which needs affine transforms\n";
    std::string items;
    for (const auto& [key, value] : g.metadata)
      if (key != "file_compression") items += (items.empty() ? "" : ", ") + key + "=" + value;
    if (!items.empty()) out += label + items + "\n";
  }
  return out;
}

}  // namespace barcast
