#pragma once
/// Reading dense scalar volumes (the input of `barcast convert volume`) into one plain struct.
///
/// Formats: headerless raw (the caller gives dims, sample type, byte order and header size), NRRD
/// (.nrrd attached, .nhdr detached; raw or gzip encoding), INRIA .inr (and .inr.gz), NumPy .npy,
/// and image stacks through OpenImageIO (one multi-page TIFF, or one 2-D image per z slice).
///
/// Every failure throws barcast::Error with a complete message "FILE: where: what", where is a
/// byte offset, a header line ("line 4 (sizes)") or "header". Sizes a header states are checked
/// against the size of the file before anything is allocated (for gzip data, against the most that
/// deflate can expand the compressed bytes to), so truncated or garbage files fail cleanly.
/// Values are converted to float as they are (no normalisation, except for image stacks, where
/// OpenImageIO maps integer pixels to 0..1); u32, i32 and f64 samples are rounded to float.
/// Non-finite samples (f32/f64 NaN or inf) are kept in `values`: dense_to_fog and
/// dense_to_level_set refuse them, naming the first such voxel (see find_non_finite).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace barcast {

/// How samples are stored in a file.
enum class SampleType { u8, i8, u16, i16, u32, i32, f32, f64 };

/// "u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64".
const char* sample_type_name(SampleType type);
/// Bytes per sample: 1, 1, 2, 2, 4, 4, 4, 8.
std::size_t sample_size(SampleType type);

/// A dense scalar volume as read.
struct DenseVolume {
  /// Number of voxels along x, y, z; every component >= 1 once read.
  glm::ivec3 dims{0};
  /// values[x + dims.x*(y + dims.y*z)], x fastest; dims.x*dims.y*dims.z of them.
  std::vector<float> values;
  /// World size of a voxel along x, y, z (positive), from the file when it says so, else 1.
  glm::dvec3 spacing{1.0};
  /// World position of the centre of voxel (0,0,0), from the file when it says so, else 0.
  glm::dvec3 origin{0.0};
  /// The samples' type as stored.
  SampleType source_type = SampleType::f32;
  /// Size of the samples as stored, uncompressed: dims product * sample_size(source_type).
  std::uint64_t source_bytes = 0;
  /// The path the volume was read from (the first one for image stacks), for messages.
  std::string source;
};

/// The layout of a headerless raw file.
struct RawLayout {
  glm::ivec3 dims{0};
  SampleType type = SampleType::u8;
  bool big_endian = false;
  std::uint64_t header_bytes = 0;  ///< bytes skipped at the start of the file
};

/// "u8"/"uint8"/"uchar", "i8"/"int8", "u16"/"uint16"/"ushort", "i16"/"int16"/"short",
/// "u32"/"uint32"/"uint", "i32"/"int32"/"int", "f32"/"float32"/"float", "f64"/"float64"/"double"
/// (any case). Throws Error ("--type: unknown sample type 'x' (expected ...)") otherwise.
SampleType parse_sample_type(const std::string& text);

/// "256x256x128" (also with 'X' or ','); every size in 1..2^30. Throws Error ("--dims: ...") otherwise.
glm::ivec3 parse_dims(const std::string& text);

/// A headerless file: header_bytes skipped, then exactly dims product samples (the file's size
/// must be header_bytes + that many bytes: anything else means the dims, type or header size are
/// wrong, and is an Error saying what the file has and what they need).
DenseVolume read_raw(const std::string& path, const RawLayout& layout);

/// NRRD, magic NRRD0001..NRRD0005. Fields used: type (every spelling of the 8 sample types; 64-bit
/// integers and "block" are refused), dimension (must be 3), sizes, endian (needed for samples of
/// more than one byte), encoding (raw, gzip/gz), spacings, space directions (diagonal only: a
/// rotated or permuted axis is an Error; a negative direction flips that axis so that every voxel
/// keeps its world position), space origin, space dimension (3 if given), data file / datafile
/// (one file, relative to the header's directory; LIST and %d patterns are refused), line skip
/// and byte skip (raw encoding only; byte skip -1 means "the data ends the file"). Other fields
/// and key:=value pairs are ignored. Attached data starts after the header's blank line; bytes
/// past the samples are ignored.
DenseVolume read_nrrd(const std::string& path);

/// INRIA .inr: a header of 256-byte blocks "#INRIMAGE-4#{ ... ##}" with XDIM, YDIM, ZDIM, VDIM
/// (must be 1), TYPE (unsigned fixed, signed fixed, float), PIXSIZE (8, 16, 32 bits; 32 or 64 for
/// float), SCALE (only 2**0), CPU (decm, alpha, pc: little endian; sun, sgi: big endian; needed
/// for samples of more than one byte), VX/VY/VZ (spacing) and TX/TY/TZ (origin); then exactly the
/// samples. A gzip-compressed file (.inr.gz, recognised by its content) is read the same way.
DenseVolume read_inr(const std::string& path);

/// NumPy .npy version 1, 2 or 3: a 3-D array of u1, i1, u2, i2, u4, i4, f4 or f8 in either byte
/// order ('<', '>', '|', '=' as little endian). C order: shape (nz, ny, nx), the last index
/// fastest; fortran_order True: shape (nx, ny, nz). Either way x is fastest in the file, as in
/// DenseVolume. The file must hold exactly the samples after the header.
DenseVolume read_npy(const std::string& path);

/// Through OpenImageIO. One path: every subimage is a z slice (a multi-page TIFF; a single 2-D
/// image is a volume one voxel deep). Several paths: one slice each (their first subimage), in
/// the order given. All slices must have the same width and height and depth 1. y is the image's
/// row, top row first. Only the first channel is read (R, or Y for grey images). Values are what
/// OpenImageIO gives as float: integer formats are mapped to 0..1 (8-bit 255 -> 1.0), half and
/// float as stored. spacing 1, origin 0; source_type is the closest SampleType of the file's
/// format (half -> f32). Images claiming more than 32768 pixels per byte of file are refused as corrupt.
DenseVolume read_image_stack(const std::vector<std::string>& paths);

/// By the path's extension (any case): with `raw` given, read_raw whatever the extension; else
/// .raw/.bin/.dat -> Error asking for --dims and --type; .nrrd/.nhdr -> read_nrrd; .inr/.inr.gz ->
/// read_inr; .npy -> read_npy; an extension OpenImageIO reads (.tif, .tiff, .png, .exr, ...) ->
/// read_image_stack({path}); anything else -> Error listing the formats. A missing file is an Error.
DenseVolume read_dense_volume(const std::string& path, const std::optional<RawLayout>& raw);

/// The index (x + dims.x*(y + dims.y*z)) of the first value that is NaN or infinite, if any.
std::optional<std::size_t> find_non_finite(const DenseVolume& volume);

}  // namespace barcast
