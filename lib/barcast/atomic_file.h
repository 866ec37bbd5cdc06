#pragma once
/// Writing outputs so that nothing half-written is ever seen under the final name.
///
/// Every output barcast writes (images, .vdb files, reports) goes to a hidden temporary next to the
/// target, ".<stem>.tmp-<pid>-<n><ext>", and is renamed over the target only once complete: the
/// rename is atomic on one filesystem, so readers see the old file or the whole new one. A process
/// that is killed leaves at most its temporaries, which name their pid; remove_stale_temporaries
/// clears those of dead processes (the batch runner does so before and after its jobs).
#include <filesystem>
#include <functional>
#include <string>

namespace barcast {

/// A temporary for `target` that is removed on destruction unless commit() moved it into place, so
/// every failure path (exceptions from libraries included) cleans up.
class AtomicFile {
 public:
  /// `target` is the final name; a symlink is followed (the file it points to is replaced).
  explicit AtomicFile(const std::string& target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// Where to write: a hidden name in the target's directory ending in the target's extension.
  const std::filesystem::path& temporary() const { return temporary_; }
  /// Syncs the temporary to disk, gives it the permissions of the file it replaces (if any) and
  /// renames it over the target. Throws barcast::Error naming `what` (the user's path) on failure.
  void commit(const std::string& what);

 private:
  std::filesystem::path target_, temporary_;
  bool committed_ = false;
};

/// Throws barcast::Error "PATH: directory DIR does not exist" unless the folder `path` would be
/// written into exists, so a command can refuse an output before spending time on it.
void check_output_directory(const std::string& path);

/// Runs `write(temporary)` and commits it over `target`; the temporary is removed if `write` throws.
void write_atomically(const std::string& target, const std::function<void(const std::filesystem::path&)>& write);

/// Writes `text` to `target` atomically; throws barcast::Error naming `target` on failure.
void write_text_atomically(const std::string& target, const std::string& text);

/// The pid a name made by AtomicFile for `target` carries, or 0 if `name` is not one of its
/// temporaries.
long temporary_owner(const std::filesystem::path& target, const std::string& name);

/// Removes the temporaries of `target` left by processes that no longer run (or, with `pid` > 0,
/// those of that process whether it runs or not). Returns how many were removed. Never throws.
int remove_stale_temporaries(const std::string& target, long pid = 0);

}  // namespace barcast
