#pragma once
/// Running a batch's tasks (batch_plan.h) as child processes, a few at a time, and reporting them.
///
/// Each task is one `barcast` process: a crash, a leak or a stuck library call costs one frame,
/// not the batch, and the children use the cores as the renderer's own threads would. The runner
/// is make-like (up-to-date outputs are skipped), keeps going past failures, and returns the
/// results in task order whatever the finishing order, so a report never depends on scheduling
/// except for the times. It cleans up after its children: their hidden temporaries
/// (atomic_file.h) are removed when they end, and with PR_SET_PDEATHSIG they die with the batch.
///
/// A task may use the outputs of earlier tasks (a convert job feeding a render job): it starts
/// only when the tasks writing its inputs have finished, and fails without running if one failed.
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "batch_plan.h"

namespace barcast::batch {

struct TaskResult {
  enum class Status { done, skipped, failed };

  Task task;
  Status status = Status::failed;
  double seconds = 0;  ///< wall time of the child process; 0 when none ran
  /// The child's exit status, 128 + N if it was killed by signal N (as shells say), 0 when no
  /// process ran (skipped, missing input, interrupted before starting).
  int exit_code = 0;
  /// Empty unless failed: the last non-empty line of the child's stderr, else "exit code N";
  /// "killed by signal N" (then ": " and that line if there is one); "interrupted";
  /// "<file>: missing input"; "<file>: not made (job \"a\" frame 3 failed)"; "cannot run ...".
  std::string error;
};

/// "done", "skipped" or "failed".
const char* to_string(TaskResult::Status status);

struct RunOptions {
  /// The program every task runs: execv(executable, {executable, task.argv...}), i.e. argv[0] is
  /// the executable itself and task.argv follows (for barcast, "/proc/self/exe" or argv[0] resolved).
  std::string executable;
  int jobs = 1;  ///< children at once, at least 1
  bool force = false;  ///< run up-to-date tasks too
  /// Called on the calling thread as each task finishes (skipped and failed ones too, and once for
  /// every task left unfinished by an interruption); `finished` counts the calls so far.
  std::function<void(const TaskResult&, size_t finished, size_t total)> on_finish;
};

/// Runs `tasks` (see the top of this file); blocks until all have finished or an interruption is
/// over. Each child has stdin and stdout on /dev/null, stderr on a pipe (its last 4 KB are kept for
/// the error text), and its own process group, so a signal reaches the whole task. A task's
/// output directory is created if missing. A task that exits 0 without writing its output fails.
///
/// While run is active, SIGINT and SIGTERM stop it starting tasks and forward SIGTERM to the
/// running ones (a second signal sends SIGKILL); the tasks they end, and those never started, fail
/// with "interrupted", then run returns normally and interrupted_signal() says which signal it was.
/// The previous handlers are restored on return. One run at a time per process.
/// Throws barcast::Error for bad options.
std::vector<TaskResult> run(const std::vector<Task>& tasks, const RunOptions& options);

/// The signal (SIGINT or SIGTERM) that interrupted the latest run(), 0 if none did.
int interrupted_signal();

/// The conventional exit status of a batch: 128 + the signal if interrupted_signal(), else 1 if any
/// task failed, else 0 (usage and manifest errors, where nothing runs, are the caller's 2).
int exit_status(const std::vector<TaskResult>& results);

/// The report (docs/batch.md): {"summary": {"total", "done", "skipped", "failed", "wall_seconds"},
/// "tasks": [{"job", "frame" (null if none), "output", "status", "seconds", "exit_code", "error",
/// "argv"}]} with the tasks in the order given.
nlohmann::json report_json(const std::vector<TaskResult>& results, double wall_seconds);

}  // namespace barcast::batch
