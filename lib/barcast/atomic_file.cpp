#include "atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <fstream>
#include <system_error>

#include "error.h"

namespace barcast {

namespace fs = std::filesystem;

namespace {

fs::path resolve_target(const std::string& path) {
  std::error_code ec;
  fs::path target = path;
  if (fs::is_symlink(target, ec)) {
    fs::path resolved = fs::weakly_canonical(target, ec);
    if (!ec) target = resolved;
  }
  return target;
}

/// ".<stem>.tmp-" : what every temporary of `target` starts with.
std::string temporary_prefix(const fs::path& target) {
  // Appended piecewise: GCC 12 gives a false -Wrestrict for "literal" + std::string at -O3.
  std::string prefix = ".";
  prefix += target.stem().string();
  prefix += ".tmp-";
  return prefix;
}

fs::path temporary_name(const fs::path& target) {
  static std::atomic<unsigned long> counter{0};
  std::string name = temporary_prefix(target);
  name += std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
  name += target.extension().string();
  return target.parent_path() / name;
}

}  // namespace

AtomicFile::AtomicFile(const std::string& target) : target_(resolve_target(target)), temporary_(temporary_name(target_)) {}

AtomicFile::~AtomicFile() {
  if (committed_) return;
  std::error_code ignored;
  fs::remove(temporary_, ignored);
}

void AtomicFile::commit(const std::string& what) {
  std::error_code ec;
  // The replaced file keeps its permissions; the data is on disk before the name points at it.
  fs::file_status old = fs::status(target_, ec);
  if (!ec && fs::exists(old)) fs::permissions(temporary_, old.permissions(), ec);
  if (int fd = ::open(temporary_.c_str(), O_RDONLY); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  fs::rename(temporary_, target_, ec);
  if (ec) throw Error(what + ": cannot move the finished file into place: " + ec.message());
  committed_ = true;
}

void write_atomically(const std::string& target, const std::function<void(const fs::path&)>& write) {
  AtomicFile file(target);
  write(file.temporary());
  file.commit(target);
}

void check_output_directory(const std::string& path) {
  const fs::path dir = fs::path(path).parent_path();
  std::error_code ec;
  if (!dir.empty() && !fs::is_directory(dir, ec)) throw Error(path + ": directory " + dir.string() + " does not exist");
}

void write_text_atomically(const std::string& target, const std::string& text) {
  check_output_directory(target);
  write_atomically(target, [&](const fs::path& tmp) {
    std::ofstream out(tmp);
    out << text;
    out.close();
    if (!out) throw Error(target + ": cannot write file");
  });
}

long temporary_owner(const fs::path& target, const std::string& name) {
  const std::string prefix = temporary_prefix(target), ext = target.extension().string();
  if (name.size() <= prefix.size() + ext.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - ext.size(), ext.size(), ext) != 0)
    return 0;
  // <pid>-<n> between the prefix and the extension.
  const std::string middle = name.substr(prefix.size(), name.size() - prefix.size() - ext.size());
  const size_t dash = middle.find('-');
  if (dash == 0 || dash == std::string::npos || dash + 1 == middle.size()) return 0;
  for (size_t i = 0; i < middle.size(); ++i)
    if (i != dash && (middle[i] < '0' || middle[i] > '9')) return 0;
  return std::stol(middle.substr(0, dash));
}

int remove_stale_temporaries(const std::string& path, long pid) {
  const fs::path target = resolve_target(path);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  int removed = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const long owner = temporary_owner(target, it->path().filename().string());
    if (owner <= 0) continue;
    const bool dead = ::kill(pid_t(owner), 0) != 0 && errno == ESRCH;
    if (pid > 0 ? owner != pid : !dead) continue;
    std::error_code ignored;
    if (fs::remove(it->path(), ignored)) ++removed;
  }
  return removed;
}

}  // namespace barcast
