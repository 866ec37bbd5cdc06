/// `barcast convert`: meshes and dense volumes to .vdb object-arrays (level sets and fog volumes).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>
#include <openvdb/io/File.h>

#include "barcast/atomic_file.h"
#include "barcast/batch_plan.h"
#include "barcast/dense_to_grid.h"
#include "barcast/dense_volume.h"
#include "barcast/error.h"
#include "barcast/file_name.h"
#include "barcast/mesh_soup.h"
#include "barcast/mesh_to_level_set.h"
#include "commands.h"

namespace barcast::cli {

namespace {

struct MeshArgs {
  std::string input, output, fog, report, sign = "auto", renormalize = "on", name = "surface";
  double voxel_size = 0, band = 3;
  int dim = 0, error_samples = 100000;
  bool quiet = false;
};

struct VolumeArgs {
  std::string input, output, report, dims, type, slices, name;
  bool big_endian = false, quiet = false;
  std::uint64_t header_bytes = 0;
  double scale = 1, offset = 0, background = 0, tolerance = 0, voxel_size = 0, band = 3;
  std::optional<double> iso;
};

MeshArgs mesh_args;
VolumeArgs volume_args;
CLI::App* convert_app = nullptr;
CLI::App* mesh_app = nullptr;
CLI::App* volume_app = nullptr;

/// `x` with three significant digits.
std::string short_number(double x) {
  std::ostringstream s;
  s.precision(3);
  s << x;
  return s.str();
}

std::string format_mb(std::uint64_t bytes) { return short_number(double(bytes) / (1024.0 * 1024.0)) + " MB"; }

void check_vdb_output(const std::string& path) {
  if (lower_extension(path) != ".vdb") throw Error(path + ": the output must be a .vdb file");
  check_output_directory(path);
}

/// Writes `grids` to `path` through a temporary renamed on success.
void write_vdb(const std::string& path, const openvdb::GridPtrVec& grids) {
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    try {
      openvdb::io::File file(tmp.string());
      file.write(grids);
      file.close();
    } catch (const openvdb::Exception& e) {
      throw Error(path + ": cannot write: " + e.what());
    }
  });
}

nlohmann::json mesh_json(const MeshReport& r) {
  return {{"format", r.format},         {"input_points", r.input_points},   {"input_polygons", r.input_polygons},
          {"merged_points", r.merged_points}, {"removed_polygons", r.removed_polygons}, {"removed_points", r.removed_points},
          {"split_polygons", r.split_polygons}, {"oriented", r.oriented},   {"border_edges", r.border_edges},
          {"holes", r.holes},           {"non_manifold_edges", r.non_manifold_edges}, {"closed", r.closed()}};
}

int run_mesh() {
  const MeshArgs& a = mesh_args;
  check_vdb_output(a.output);
  if (!a.fog.empty()) check_vdb_output(a.fog);
  if (a.voxel_size > 0 && a.dim > 0) throw Error("give --voxel-size or --dim, not both");
  MeshToLevelSetOptions options;
  options.voxel_size = a.voxel_size;
  options.dim = a.voxel_size > 0 ? 0 : (a.dim > 0 ? a.dim : 256);
  options.half_width = a.band;
  options.name = a.name;
  if (a.sign == "auto") options.sign = MeshSign::automatic;
  else if (a.sign == "flood") options.sign = MeshSign::flood_fill;
  else if (a.sign == "winding") options.sign = MeshSign::winding_number;
  else throw Error("--sign " + a.sign + ": expected auto, flood or winding");
  if (a.renormalize == "auto") options.renormalize = Renormalize::automatic;
  else if (a.renormalize == "on") options.renormalize = Renormalize::on;
  else if (a.renormalize == "off") options.renormalize = Renormalize::off;
  else throw Error("--renormalize " + a.renormalize + ": expected auto, on or off");

  MeshReport report;
  const TriangleMesh mesh = read_mesh(a.input, &report);
  if (!a.quiet) {
    std::cerr << "barcast: " << a.input << ": " << mesh.points.size() << " points, " << mesh.triangles.size() << " triangles";
    if (report.merged_points || report.removed_polygons || report.split_polygons)
      std::cerr << " (repaired: " << report.merged_points << " duplicate points merged, " << report.removed_polygons
                << " degenerate or duplicate polygons removed, " << report.split_polygons << " polygons triangulated)";
    std::cerr << "\n";
    if (report.closed()) std::cerr << "barcast: " << a.input << ": closed and oriented\n";
    else
      std::cerr << "barcast: " << a.input << ": not closed: " << report.holes << " holes (" << report.border_edges
                << " border edges), " << report.non_manifold_edges << " non-manifold edges"
                << (report.oriented ? "" : ", not consistently orientable") << "\n";
  }
  MeshConversion conversion;
  openvdb::FloatGrid::Ptr grid = mesh_to_level_set(mesh, report, options, &conversion);
  const SurfaceError error = a.error_samples > 0 ? surface_error(mesh, *grid, a.error_samples) : SurfaceError{};
  openvdb::FloatGrid::Ptr fog = a.fog.empty() ? nullptr : level_set_to_fog(*grid);
  write_vdb(a.output, {grid});
  if (fog) write_vdb(a.fog, {fog});
  if (!a.quiet) {
    std::cerr << "barcast: " << a.output << ": voxel " << conversion.voxel_size << ", sign by " << to_string(conversion.sign)
              << (conversion.sign == MeshSign::flood_fill ? (conversion.renormalized ? ", renormalized" : ", not renormalized") : "")
              << ", " << conversion.active_voxels << " active voxels, " << format_mb(conversion.memory_bytes) << ", "
              << short_number(conversion.seconds) << " s\n";
    if (error.samples)
      std::cerr << "barcast: " << a.output << ": surface error over " << error.samples << " mesh samples: mean "
                << short_number(error.mean) << ", p99 " << short_number(error.p99) << ", max " << short_number(error.max) << " voxels" << (error.outside_band ? ", " : "")
                << (error.outside_band ? std::to_string(error.outside_band) + " samples outside the band" : "") << "\n";
  }
  if (!a.report.empty()) {
    nlohmann::json j = {{"input", a.input},
                        {"output", a.output},
                        {"mesh", mesh_json(report)},
                        {"level_set",
                         {{"voxel_size", conversion.voxel_size},
                          {"half_width", a.band},
                          {"sign", to_string(conversion.sign)},
                          {"renormalized", conversion.renormalized},
                          {"self_intersecting", conversion.self_intersecting},
                          {"active_voxels", conversion.active_voxels},
                          {"memory_bytes", conversion.memory_bytes},
                          {"seconds", conversion.seconds}}}};
    if (error.samples)
      j["surface_error_voxels"] = {{"samples", error.samples}, {"outside_band", error.outside_band}, {"mean", error.mean},
                                   {"rms", error.rms},         {"p99", error.p99},                   {"max", error.max}};
    if (fog) j["fog"] = {{"output", a.fog}, {"active_voxels", fog->activeVoxelCount()}, {"memory_bytes", fog->memUsage()}};
    write_text_atomically(a.report, j.dump(2) + "\n");
  }
  return 0;
}

int run_volume() {
  const VolumeArgs& a = volume_args;
  check_vdb_output(a.output);
  // The input: one file, or an image sequence (a frame token and --slices) read slice by slice.
  DenseVolume volume;
  if (batch::has_frame_token(a.input)) {
    if (a.slices.empty()) throw Error(a.input + ": an image sequence needs --slices (e.g. --slices 1-64)");
    std::vector<int> slices;
    try {
      slices = batch::parse_frames(a.slices);
    } catch (const Error& e) {
      throw Error(std::string("--slices: ") + e.what());
    }
    std::vector<std::string> paths;
    for (int f : slices) paths.push_back(batch::expand_frame(a.input, f));
    volume = read_image_stack(paths);
  } else {
    if (!a.slices.empty()) throw Error("--slices: only for an image sequence (an input with ####, %04d or $F4)");
    std::optional<RawLayout> raw;
    if (!a.dims.empty() || !a.type.empty() || a.big_endian || a.header_bytes) {
      RawLayout layout;
      if (a.dims.empty()) throw Error(a.input + ": a raw volume needs --dims WxHxD");
      layout.dims = parse_dims(a.dims);
      layout.type = a.type.empty() ? SampleType::u8 : parse_sample_type(a.type);
      layout.big_endian = a.big_endian;
      layout.header_bytes = a.header_bytes;
      raw = layout;
    }
    volume = read_dense_volume(a.input, raw);
  }
  DenseToGridOptions options;
  options.scale = a.scale, options.offset = a.offset;
  options.background = float(a.background), options.tolerance = float(a.tolerance);
  if (a.voxel_size > 0) options.voxel_size = a.voxel_size;
  options.name = a.name;
  ConversionReport report;
  openvdb::FloatGrid::Ptr grid = a.iso ? dense_to_level_set(volume, *a.iso, float(a.band), options, &report)
                                       : dense_to_fog(volume, options, &report);
  write_vdb(a.output, {grid});
  if (!a.quiet)
    std::cerr << "barcast: " << a.input << ": " << volume.dims.x << "x" << volume.dims.y << "x" << volume.dims.z << " "
              << sample_type_name(volume.source_type) << " (" << format_mb(report.source_bytes) << " as stored, "
              << format_mb(report.dense_bytes) << " as floats)\n"
              << "barcast: " << a.output << ": " << (a.iso ? "level set" : "fog volume") << " \"" << grid->getName() << "\", "
              << report.active_voxels << " active voxels, " << report.leaf_nodes << " leaves, " << report.tiles << " tiles, "
              << format_mb(report.grid_bytes) << " ("
              << short_number(double(report.dense_bytes) / double(std::max<std::uint64_t>(1, report.grid_bytes)))
              << "x smaller than dense floats), " << short_number(report.seconds) << " s\n";
  if (!a.report.empty()) {
    nlohmann::json j = {{"input", a.input},
                        {"output", a.output},
                        {"dims", {volume.dims.x, volume.dims.y, volume.dims.z}},
                        {"type", sample_type_name(volume.source_type)},
                        {"spacing", {volume.spacing.x, volume.spacing.y, volume.spacing.z}},
                        {"grid", grid->getName()},
                        {"class", a.iso ? "level set" : "fog volume"},
                        {"source_bytes", report.source_bytes},
                        {"dense_bytes", report.dense_bytes},
                        {"grid_bytes", report.grid_bytes},
                        {"active_voxels", report.active_voxels},
                        {"leaf_nodes", report.leaf_nodes},
                        {"tiles", report.tiles},
                        {"seconds", report.seconds}};
    if (a.iso) j["iso"] = *a.iso;
    write_text_atomically(a.report, j.dump(2) + "\n");
  }
  return 0;
}

}  // namespace

void add_convert_command(CLI::App& app) {
  convert_app = app.add_subcommand("convert", "Convert meshes and dense volumes to .vdb object-arrays");
  convert_app->require_subcommand(1);
  MeshArgs& a = mesh_args;
  mesh_app = convert_app->add_subcommand(
      "mesh", "A mesh (.obj, .ply, .stl, .off) to a level set: read and repaired with CGAL, converted with OpenVDB");
  mesh_app->add_option("input", a.input, "The mesh")->required();
  mesh_app->add_option("output", a.output, "The level set .vdb to write")->required();
  mesh_app->add_option("--voxel-size", a.voxel_size, "Voxel size in the mesh's units")->check(CLI::PositiveNumber);
  mesh_app->add_option("--dim", a.dim, "Voxels across the longest side of the mesh (default 256, as vdb_tool -mesh2ls)")
      ->check(CLI::Range(1, 65536));
  mesh_app->add_option("--band", a.band, "Narrow-band half width in voxels (default 3)")->check(CLI::Range(1.0, 1000.0));
  mesh_app->add_option("--sign", a.sign,
                       "How inside is found: auto (flood fill for closed meshes, winding number otherwise), flood, winding");
  mesh_app->add_option("--renormalize", a.renormalize,
                       "OpenVDB's renormalization after a flood fill, which smooths self-intersections and evens the outer band "
                       "but moves the zero set: on (default, as vdb_tool), auto (only for meshes CGAL finds self-intersecting: "
                       "the closest zero set), off");
  mesh_app->add_option("--name", a.name, "Name of the level-set grid (default: surface)");
  mesh_app->add_option("--fog", a.fog, "Also write a fog volume of the shape (OpenVDB's sdfToFogVolume) to this .vdb");
  mesh_app->add_option("--report", a.report, "Write a JSON report (mesh repair, topology, level set, surface error)");
  mesh_app->add_option("--error-samples", a.error_samples,
                       "Mesh points at which the surface error is measured (default 100000; 0: skip)")
      ->check(CLI::NonNegativeNumber);
  mesh_app->add_flag("-q,--quiet", a.quiet, "No summary on stderr");

  VolumeArgs& v = volume_args;
  volume_app = convert_app->add_subcommand(
      "volume", "A dense volume (.raw, .nrrd/.nhdr, .inr, .npy, multi-page .tif, an image sequence) to a sparse fog "
                "volume or, with --level-set ISO, a level set");
  volume_app->add_option("input", v.input, "The volume; an image sequence as a pattern (slice.####.png) with --slices")->required();
  volume_app->add_option("output", v.output, "The .vdb to write")->required();
  volume_app->add_option("--dims", v.dims, "Raw input: the size WxHxD (x fastest)")->group("raw input");
  volume_app->add_option("--type", v.type, "Raw input: sample type u8, i8, u16, i16, u32, i32, f32, f64 (default u8)")->group("raw input");
  volume_app->add_flag("--big-endian", v.big_endian, "Raw input: samples are big-endian")->group("raw input");
  volume_app->add_option("--header-bytes", v.header_bytes, "Raw input: bytes to skip before the samples")->group("raw input");
  volume_app->add_option("--slices", v.slices, "Image sequence: the slice numbers, as frames (1-64, 0-99x2)");
  volume_app->add_option("--scale", v.scale, "Multiply every value by this, before --offset (default 1)");
  volume_app->add_option("--offset", v.offset, "Add this to every value (default 0)");
  volume_app->add_option("--background", v.background, "The grid's background value (default 0)");
  volume_app->add_option("--tolerance", v.tolerance,
                         "Values within this of the background are not stored, and near-constant blocks become tiles (default 0)")
      ->check(CLI::NonNegativeNumber);
  volume_app->add_option("--voxel-size", v.voxel_size, "World size of a voxel (default: the file's spacing, else 1)")
      ->check(CLI::PositiveNumber);
  volume_app->add_option("--level-set", v.iso, "Write a level set of the surface value = ISO (inside where value > ISO) instead of fog");
  volume_app->add_option("--band", v.band, "Level set: narrow-band half width in voxels (default 3)")->check(CLI::Range(1.0, 1000.0));
  volume_app->add_option("--name", v.name, "Grid name (default: density for fog, surface for a level set)");
  volume_app->add_option("--report", v.report, "Write a JSON report (sizes, memory before and after, counts)");
  volume_app->add_flag("-q,--quiet", v.quiet, "No summary on stderr");
}

bool convert_command_given() { return convert_app && *convert_app; }

int run_convert_command() {
  if (*mesh_app) return run_mesh();
  if (*volume_app) return run_volume();
  return 2;
}

}  // namespace barcast::cli
