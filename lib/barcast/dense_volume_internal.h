#pragma once
/// What the dense volume readers share (not barcast's API: only dense_*.cpp include this).
///
/// read_raw (dense_volume.cpp), read_nrrd (dense_nrrd.cpp), read_inr (dense_inr.cpp), read_npy
/// (dense_npy.cpp) and read_image_stack (dense_image_stack.cpp) check sizes, read bytes, decode
/// samples and word their messages the same way: the helpers for that are declared here, once, so
/// that each format's file holds only that format, and defined in dense_volume.cpp. Messages
/// follow dense_volume.h: "FILE: where: what", with bytes from files kept printable (clean, quote).
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "dense_volume.h"

namespace barcast::dense_detail {

// ---- text

/// Bytes read from files can be anything: keep them printable and short in messages.
std::string clean(const std::string& text, std::size_t limit = 60);
/// clean(text) in single quotes.
std::string quote(const std::string& text);
/// ASCII lower case.
std::string lower(std::string text);
/// Without leading and trailing white space.
std::string trim(const std::string& text);
/// The words between runs of white space.
std::vector<std::string> split_ws(const std::string& text);
/// "WxHxD".
std::string dims_text(const glm::ivec3& d);
/// The whole of `text` as an integer (a leading '+' allowed); false if it is not one.
bool parse_int(const std::string& text, long long& out);
/// The whole of `text` as a number (a leading '+' allowed); false if it is not one.
bool parse_double(const std::string& text, double& out);

// ---- sizes and files

inline constexpr long long kMaxDim = 1ll << 30;        // OpenVDB coordinates are 32-bit
inline constexpr std::uint64_t kMaxVoxels = 1ull << 40;  // 4 TB of floats: more is a corrupt header

/// The number of voxels of `dims`, checked (every size >= 1, at most kMaxDim, product at most
/// kMaxVoxels); `where` prefixes the message.
std::uint64_t voxel_count(const glm::ivec3& dims, const std::string& where);
/// The size of a regular file; a missing file or a directory is an Error.
std::uint64_t file_size(const std::string& path);
/// Opens `path` for binary reading; failure is an Error.
void open_file(std::ifstream& is, const std::string& path);

// ---- byte sources: a file from an offset, or a gzip stream in a file from an offset

struct ByteSource {
  virtual ~ByteSource() = default;
  /// Up to n bytes into dst; fewer only at the end of the data.
  virtual std::size_t read(unsigned char* dst, std::size_t n) = 0;
  /// After the last sample: an Error if the data is known to be incomplete (a gzip stream cut
  /// short after its samples, before its end).
  virtual void finish() {}
};

class FileSource : public ByteSource {
 public:
  FileSource(const std::string& path, std::uint64_t offset);
  std::size_t read(unsigned char* dst, std::size_t n) override;

 private:
  std::ifstream is_;
};

/// Inflates gzip (or zlib) data starting at `offset` of a file. Corrupt data is an Error naming the
/// compressed byte offset (messages start with `label`); data that ends early just gives fewer
/// bytes. (A factory, so that zlib stays out of this header.)
std::unique_ptr<ByteSource> open_gzip_source(const std::string& path, std::uint64_t offset, std::string label);

/// Deflate expands at most about 1032:1; a header asking for more than that of a compressed
/// payload is corrupt (checked before allocating).
void check_gzip_bound(const std::string& label, std::uint64_t compressed, std::uint64_t needed);

// ---- decoding samples

/// An unsigned integer of sizeof(U) bytes at p, big or little endian.
template <class U>
U load(const unsigned char* p, bool big) {
  U v = 0;
  for (std::size_t k = 0; k < sizeof(U); ++k) {
    U byte = big ? p[k] : p[sizeof(U) - 1 - k];
    v = static_cast<U>((v << 8) | byte);
  }
  return v;
}

/// Fills volume.values with dims product samples from `src`; a short read is an Error
/// "`label`: data ends after X of Y bytes". `dims` must have been checked by voxel_count.
void read_samples(ByteSource& src, DenseVolume& volume, bool big, const std::string& label);

}  // namespace barcast::dense_detail
