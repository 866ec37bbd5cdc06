#include "dense_volume.h"

#include <algorithm>
#include <fstream>
#include <memory>
#include <new>

#include <OpenImageIO/imageio.h>

#include "dense_volume_internal.h"
#include "error.h"

namespace barcast {
using namespace dense_detail;
namespace {

// ---- images

SampleType oiio_sample_type(OIIO::TypeDesc t) {
  switch (t.basetype) {
    case OIIO::TypeDesc::UINT8: return SampleType::u8;
    case OIIO::TypeDesc::INT8: return SampleType::i8;
    case OIIO::TypeDesc::UINT16: return SampleType::u16;
    case OIIO::TypeDesc::INT16: return SampleType::i16;
    case OIIO::TypeDesc::UINT32: return SampleType::u32;
    case OIIO::TypeDesc::INT32: return SampleType::i32;
    case OIIO::TypeDesc::DOUBLE: return SampleType::f64;
    default: return SampleType::f32;
  }
}

/// TIFF readers trust the file's offsets, and a truncated multi-page TIFF just looks shorter:
/// walks the directory chain (classic and BigTIFF) checking that every directory, every
/// out-of-line tag value and every strip or tile lies within the file. Returns the number of
/// directories (pages), or 0 if the file is not a TIFF.
std::size_t check_tiff_structure(const std::string& path) {
  const std::uint64_t size = file_size(path);
  std::ifstream is;
  open_file(is, path);
  auto bytes_at = [&](std::uint64_t at, std::size_t n, unsigned char* out) {
    if (at > size || n > size - at) return false;
    is.clear();
    is.seekg(static_cast<std::streamoff>(at));
    is.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
    return static_cast<std::size_t>(is.gcount()) == n;
  };
  unsigned char h[16] = {0};
  if (!bytes_at(0, 8, h)) return 0;
  bool big;
  if (h[0] == 'I' && h[1] == 'I') big = false;
  else if (h[0] == 'M' && h[1] == 'M') big = true;
  else return 0;
  const unsigned magic = load<std::uint16_t>(h + 2, big);
  if (magic != 42 && magic != 43) return 0;
  const bool bigtiff = magic == 43;
  std::uint64_t next;
  if (bigtiff) {
    if (!bytes_at(0, 16, h)) throw Error(path + ": byte offset 8: BigTIFF header is truncated");
    next = load<std::uint64_t>(h + 8, big);
  } else {
    next = load<std::uint32_t>(h + 4, big);
  }
  auto fail = [&](std::uint64_t at, const std::string& what) {
    throw Error(path + ": byte offset " + std::to_string(at) + ": " + what + " (the TIFF file is truncated or corrupt)");
  };
  const std::size_t offset_size = bigtiff ? 8 : 4, entry_size = bigtiff ? 20 : 12;
  std::size_t pages = 0;
  std::vector<std::uint64_t> seen;
  while (next != 0) {
    if (std::find(seen.begin(), seen.end(), next) != seen.end() || seen.size() > 100000)
      fail(next, "the directory chain loops");
    seen.push_back(next);
    const std::uint64_t dir = next;
    unsigned char c[8];
    if (!bytes_at(dir, bigtiff ? 8 : 2, c)) fail(dir, "directory " + std::to_string(pages) + " lies past the end of the file");
    const std::uint64_t n = bigtiff ? load<std::uint64_t>(c, big) : load<std::uint16_t>(c, big);
    const std::uint64_t first = dir + (bigtiff ? 8 : 2);
    if (n > 100000 || first + n * entry_size + offset_size > size)
      fail(dir, "directory " + std::to_string(pages) + " runs past the end of the file");
    std::vector<unsigned char> entries(static_cast<std::size_t>(n * entry_size + offset_size));
    if (!bytes_at(first, entries.size(), entries.data())) fail(dir, "cannot read directory " + std::to_string(pages));
    std::vector<std::uint64_t> offsets[2], counts[2];  // strips, tiles
    for (std::uint64_t k = 0; k < n; ++k) {
      const unsigned char* e = entries.data() + k * entry_size;
      const unsigned tag = load<std::uint16_t>(e, big), type = load<std::uint16_t>(e + 2, big);
      const std::uint64_t count = bigtiff ? load<std::uint64_t>(e + 4, big) : load<std::uint32_t>(e + 4, big);
      static const unsigned sizes[19] = {0, 1, 1, 2, 4, 8, 1, 1, 2, 4, 8, 4, 8, 4, 0, 0, 8, 8, 8};
      const unsigned tsize = type < 19 ? sizes[type] : 0;
      if (tsize == 0) continue;  // unknown types are skipped by readers too
      if (count > size) fail(first + k * entry_size, "tag " + std::to_string(tag) + " has " + std::to_string(count) + " values");
      const std::uint64_t bytes = count * tsize;
      const unsigned char* inline_value = e + (bigtiff ? 12 : 8);
      std::vector<unsigned char> value;
      if (bytes <= offset_size) {
        value.assign(inline_value, inline_value + bytes);
      } else {
        const std::uint64_t at = bigtiff ? load<std::uint64_t>(inline_value, big) : load<std::uint32_t>(inline_value, big);
        if (at > size || bytes > size - at)
          fail(first + k * entry_size, "the values of tag " + std::to_string(tag) + " lie past the end of the file");
        if (tag == 273 || tag == 279 || tag == 324 || tag == 325) {
          value.resize(static_cast<std::size_t>(bytes));
          if (!bytes_at(at, value.size(), value.data())) fail(at, "cannot read tag " + std::to_string(tag));
        }
      }
      if (tag == 273 || tag == 279 || tag == 324 || tag == 325) {
        std::vector<std::uint64_t>& out = (tag == 273 || tag == 324 ? offsets : counts)[tag >= 324 ? 1 : 0];
        for (std::uint64_t i = 0; i < count; ++i) {
          const unsigned char* p = value.data() + i * tsize;
          out.push_back(tsize == 2 ? load<std::uint16_t>(p, big) : tsize == 4 ? load<std::uint32_t>(p, big) : load<std::uint64_t>(p, big));
        }
      }
    }
    for (int kind = 0; kind < 2; ++kind)
      for (std::size_t i = 0; i < offsets[kind].size() && i < counts[kind].size(); ++i)
        if (offsets[kind][i] > size || counts[kind][i] > size - offsets[kind][i])
          fail(offsets[kind][i], std::string(kind ? "tile " : "strip ") + std::to_string(i) + " of page " + std::to_string(pages) +
                                     " runs past the end of the file");
    const unsigned char* link = entries.data() + n * entry_size;
    next = bigtiff ? load<std::uint64_t>(link, big) : load<std::uint32_t>(link, big);
    ++pages;
  }
  if (pages == 0) fail(bigtiff ? 8 : 4, "no image directory");
  return pages;
}

std::string oiio_error(const std::string& text) {
  std::string t = clean(trim(text), 200);
  return t.empty() ? "unknown error" : t;
}

}  // namespace

DenseVolume read_image_stack(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("image stack: no image files given");
  struct Slice {
    std::string path;
    int subimage;
  };
  std::vector<Slice> slices;
  DenseVolume v;
  v.source = paths.front();
  int width = 0, height = 0;
  std::uint64_t total_bytes = 0;
  bool first = true;
  for (const std::string& path : paths) {
    total_bytes += file_size(path);
    const std::size_t tiff_pages = check_tiff_structure(path);
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw Error(path + ": cannot read as an image (" + oiio_error(OIIO::geterror()) + ")");
    int n = 0;
    while (true) {
      if (n > 0 && (paths.size() > 1 || !in->seek_subimage(n, 0))) break;
      const OIIO::ImageSpec& spec = in->spec();
      const std::string where = path + (n > 0 || paths.size() == 1 ? ": subimage " + std::to_string(n) : std::string());
      if (spec.depth != 1)
        throw Error(where + ": a volume image (depth " + std::to_string(spec.depth) + ") is not supported, only 2-D slices");
      if (spec.width < 1 || spec.height < 1 || spec.nchannels < 1)
        throw Error(where + ": empty image (" + std::to_string(spec.width) + "x" + std::to_string(spec.height) + ")");
      if (first) {
        width = spec.width;
        height = spec.height;
        v.source_type = oiio_sample_type(spec.format);
        first = false;
      } else if (spec.width != width || spec.height != height) {
        throw Error(where + ": slice is " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                    ", the first is " + std::to_string(width) + "x" + std::to_string(height));
      }
      slices.push_back({path, n});
      ++n;
      if (slices.size() > std::size_t(kMaxDim)) throw Error(path + ": too many subimages");
    }
    (void)in->geterror();  // seeking past the last subimage leaves an error message
    if (paths.size() == 1 && tiff_pages > std::size_t(n))
      throw Error(path + ": only " + std::to_string(n) + " of the file's " + std::to_string(tiff_pages) +
                  " TIFF pages can be read (the file is truncated or corrupt)");
    in->close();
  }
  v.dims = glm::ivec3(width, height, int(slices.size()));
  const std::uint64_t count = voxel_count(v.dims, paths.front() + ": image size");
  if (count > std::max<std::uint64_t>(total_bytes, 1) * 32768)
    throw Error(paths.front() + ": " + dims_text(v.dims) + " pixels from " + std::to_string(total_bytes) +
                " bytes of files: corrupt image size");
  v.source_bytes = count * sample_size(v.source_type);
  try {
    v.values.resize(count);
  } catch (const std::bad_alloc&) {
    throw Error(paths.front() + ": out of memory for " + std::to_string(count) + " voxels");
  }
  const std::size_t slice = std::size_t(width) * std::size_t(height);
  std::unique_ptr<OIIO::ImageInput> in;
  std::string open_path;
  for (std::size_t z = 0; z < slices.size(); ++z) {
    const Slice& s = slices[z];
    if (!in || open_path != s.path) {
      if (in) in->close();
      in = OIIO::ImageInput::open(s.path);
      open_path = s.path;
      if (!in) throw Error(s.path + ": cannot read as an image (" + oiio_error(OIIO::geterror()) + ")");
    }
    const std::string where = s.path + (paths.size() == 1 ? ": subimage " + std::to_string(s.subimage) : std::string());
    if (!in->read_image(s.subimage, 0, 0, 1, OIIO::TypeDesc::FLOAT, v.values.data() + z * slice))
      throw Error(where + ": cannot read pixels (" + oiio_error(in->geterror()) + ")");
  }
  return v;
}

}  // namespace barcast
