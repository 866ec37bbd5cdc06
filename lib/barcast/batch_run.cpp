#include "batch_run.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>

#include "atomic_file.h"
#include "error.h"

namespace barcast::batch {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

/// How much of a child's stderr is kept: enough for the last lines of any error message.
constexpr size_t kStderrTail = 4096;

/// The self-pipe's write end while run() is active: the handler only writes the signal's number
/// there (async-signal-safe), and the loop, which polls the read end, does the rest.
int g_wake_write = -1;
int g_interrupted = 0;

void on_signal(int sig) {
  const int saved = errno;
  const unsigned char byte = static_cast<unsigned char>(sig);
  if (g_wake_write >= 0) {
    ssize_t ignored = ::write(g_wake_write, &byte, 1);
    (void)ignored;  // a full pipe already holds enough wake-ups
  }
  errno = saved;
}

std::string errno_text(int e) { return std::strerror(e); }

/// SIGINT and SIGTERM handled through the self-pipe for the lifetime of the object; the previous
/// dispositions come back on destruction, exceptions included.
class Signals {
 public:
  Signals() {
    if (::pipe2(fds_, O_CLOEXEC | O_NONBLOCK) != 0) throw Error("batch: cannot create a pipe: " + errno_text(errno));
    g_wake_write = fds_[1];
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
    // Children are collected with waitpid: an ignored SIGCHLD would have the kernel reap them first.
    ::sigaction(SIGCHLD, nullptr, &old_chld_);
    if (old_chld_.sa_handler == SIG_IGN || (old_chld_.sa_flags & SA_NOCLDWAIT)) {
      struct sigaction dfl {};
      dfl.sa_handler = SIG_DFL;
      sigemptyset(&dfl.sa_mask);
      ::sigaction(SIGCHLD, &dfl, nullptr);
      restore_chld_ = true;
    }
  }
  ~Signals() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
    if (restore_chld_) ::sigaction(SIGCHLD, &old_chld_, nullptr);
    g_wake_write = -1;
    ::close(fds_[0]);
    ::close(fds_[1]);
  }
  Signals(const Signals&) = delete;
  Signals& operator=(const Signals&) = delete;

  int fd() const { return fds_[0]; }
  /// The signals received since the last call, in order.
  std::vector<int> take() {
    std::vector<int> got;
    unsigned char buffer[64];
    ssize_t n;
    while ((n = ::read(fds_[0], buffer, sizeof buffer)) > 0) got.insert(got.end(), buffer, buffer + n);
    return got;
  }

 private:
  int fds_[2] = {-1, -1};
  struct sigaction old_int_ {}, old_term_ {}, old_chld_ {};
  bool restore_chld_ = false;
};

struct Child {
  size_t task = 0;
  std::string output;  ///< the task's, for removing its temporaries
  pid_t pid = -1;
  int err = -1;  ///< read end of the child's stderr; -1 once closed
  std::string tail;  ///< the end of its stderr
  Clock::time_point start;
  bool reaped = false;
  int status = 0;  ///< from waitpid
  bool interrupted = false;
};

/// Reads what the child's stderr pipe holds now, keeping the tail; closes it at end of file.
void drain(Child& c) {
  char buffer[8192];
  while (c.err >= 0) {
    const ssize_t n = ::read(c.err, buffer, sizeof buffer);
    if (n > 0) {
      c.tail.append(buffer, size_t(n));
      if (c.tail.size() > 2 * kStderrTail) c.tail.erase(0, c.tail.size() - kStderrTail);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      break;
    } else {
      ::close(c.err);
      c.err = -1;
    }
  }
}

/// The last non-empty line of `text`, trimmed.
std::string last_line(const std::string& text) {
  const char* space = " \t\r\n\f\v";
  const size_t end = text.find_last_not_of(space);
  if (end == std::string::npos) return "";
  const size_t newline = text.find_last_of('\n', end);
  const size_t begin = text.find_first_not_of(space, newline == std::string::npos ? 0 : newline + 1);
  return text.substr(begin, end + 1 - begin);
}

void wait_for(pid_t pid, int& status) {
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
}

/// Signals the child's process group (the task and anything it started), or the child alone if the
/// group is gone already.
void signal_child(const Child& c, int sig) {
  if (::kill(-c.pid, sig) != 0) ::kill(c.pid, sig);
}

/// Starts `task`; on failure returns the error text (the process, if any, has been collected).
std::optional<std::string> spawn(const std::string& executable, const Task& task, Child& c) {
  // Everything the child needs is built before fork: after it, in a process with other threads
  // (TBB's), only async-signal-safe calls are allowed.
  std::vector<std::string> args;
  args.push_back(executable);
  args.insert(args.end(), task.argv.begin(), task.argv.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  int err[2], exec_status[2];
  if (::pipe2(err, O_CLOEXEC) != 0) return "cannot create a pipe: " + errno_text(errno);
  // Closed by a successful exec (O_CLOEXEC), else carries the exec's errno.
  if (::pipe2(exec_status, O_CLOEXEC) != 0) {
    const int e = errno;
    ::close(err[0]);
    ::close(err[1]);
    return "cannot create a pipe: " + errno_text(e);
  }
  const int devnull = ::open("/dev/null", O_RDWR | O_CLOEXEC);
  if (devnull < 0) {
    const int e = errno;
    for (int fd : {err[0], err[1], exec_status[0], exec_status[1]}) ::close(fd);
    return "cannot open /dev/null: " + errno_text(e);
  }

  // Blocked across fork so the child cannot run our handler before it resets it.
  sigset_t block, old_mask;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  ::pthread_sigmask(SIG_BLOCK, &block, &old_mask);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigemptyset(&dfl.sa_mask);
    ::sigaction(SIGINT, &dfl, nullptr);
    ::sigaction(SIGTERM, &dfl, nullptr);
    // A batch killed outright (SIGKILL, OOM) must not leave children writing files.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(128 + SIGTERM);  // it died before the prctl
    ::dup2(devnull, STDIN_FILENO);
    ::dup2(devnull, STDOUT_FILENO);
    ::dup2(err[1], STDERR_FILENO);
    ::pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
    ::execv(argv[0], argv.data());
    const int e = errno;
    ssize_t ignored = ::write(exec_status[1], &e, sizeof e);
    (void)ignored;
    ::_exit(127);
  }
  const int fork_errno = errno;
  if (pid > 0) ::setpgid(pid, pid);  // here too, so that signalling the group right away works
  ::pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  ::close(err[1]);
  ::close(exec_status[1]);
  ::close(devnull);
  if (pid < 0) {
    ::close(err[0]);
    ::close(exec_status[0]);
    return "cannot start a process: " + errno_text(fork_errno);
  }
  int child_errno = 0;
  ssize_t n;
  do n = ::read(exec_status[0], &child_errno, sizeof child_errno);
  while (n < 0 && errno == EINTR);
  ::close(exec_status[0]);
  c.pid = pid;
  c.err = err[0];
  ::fcntl(c.err, F_SETFL, ::fcntl(c.err, F_GETFL) | O_NONBLOCK);
  if (n == sizeof child_errno) {
    wait_for(pid, c.status);
    c.reaped = true;
    ::close(c.err);
    c.err = -1;
    return "cannot run " + executable + ": " + errno_text(child_errno);
  }
  return std::nullopt;
}

/// The children still running; if run() leaves by an exception they are killed and collected, so
/// nothing outlives it.
struct Running {
  std::vector<Child> children;
  ~Running() {
    for (Child& c : children) {
      if (!c.reaped) {
        signal_child(c, SIGKILL);
        wait_for(c.pid, c.status);
        remove_stale_temporaries(c.output, c.pid);
      }
      if (c.err >= 0) ::close(c.err);
    }
  }
};

std::string normal(const std::string& path) { return fs::path(path).lexically_normal().string(); }

}  // namespace

const char* to_string(TaskResult::Status status) {
  switch (status) {
    case TaskResult::Status::done: return "done";
    case TaskResult::Status::skipped: return "skipped";
    case TaskResult::Status::failed: return "failed";
  }
  return "failed";
}

int interrupted_signal() { return g_interrupted; }

std::vector<TaskResult> run(const std::vector<Task>& tasks, const RunOptions& options) {
  if (options.executable.empty()) throw Error("batch: no executable to run the tasks with");
  if (options.jobs < 1) throw Error("batch: jobs must be at least 1, not " + std::to_string(options.jobs));
  g_interrupted = 0;
  const size_t n = tasks.size(), slots = size_t(options.jobs);

  // A task waits for the earlier tasks that write its inputs. Only earlier ones, so no cycles.
  std::vector<std::vector<size_t>> depends(n);
  {
    std::map<std::string, size_t> writer;
    for (size_t i = 0; i < n; ++i) {
      for (const auto& in : tasks[i].inputs)
        if (auto it = writer.find(normal(in)); it != writer.end()) depends[i].push_back(it->second);
      writer.emplace(normal(tasks[i].output), i);
    }
  }

  enum class State { pending, running, finished };
  std::vector<State> state(n, State::pending);
  std::vector<TaskResult> results(n);
  size_t finished = 0;
  const auto finish = [&](size_t i, TaskResult::Status status, std::string error, int exit_code = 0,
                          double seconds = 0) {
    TaskResult& r = results[i];
    r.task = tasks[i];
    r.status = status;
    r.error = std::move(error);
    r.exit_code = exit_code;
    r.seconds = seconds;
    state[i] = State::finished;
    ++finished;
    if (options.on_finish) options.on_finish(r, finished, n);
  };

  Signals signals;
  Running running;
  size_t cursor = 0;  // tasks before it are all started or finished
  int interrupted = 0;

  const auto start_ready = [&] {
    while (cursor < n && state[cursor] != State::pending) ++cursor;
    for (size_t i = cursor; i < n && running.children.size() < slots; ++i) {
      if (state[i] != State::pending) continue;
      const Task& t = tasks[i];
      std::optional<size_t> failed_dependency;
      bool waiting = false;
      for (size_t d : depends[i]) {
        if (state[d] != State::finished)
          waiting = true;
        else if (results[d].status == TaskResult::Status::failed)
          failed_dependency = d;
      }
      if (waiting) continue;
      if (failed_dependency) {
        finish(i, TaskResult::Status::failed,
               tasks[*failed_dependency].output + ": not made (" + describe(tasks[*failed_dependency]) + " failed)");
        continue;
      }
      std::error_code ec;
      std::optional<std::string> missing;
      for (const auto& in : t.inputs)
        if (!fs::exists(in, ec)) {
          missing = in;
          break;
        }
      if (missing) {
        finish(i, TaskResult::Status::failed, *missing + ": missing input");
        continue;
      }
      if (!options.force && up_to_date(t)) {
        finish(i, TaskResult::Status::skipped, "");
        continue;
      }
      remove_stale_temporaries(t.output);  // those of dead processes, from an earlier killed run
      if (const fs::path dir = fs::path(t.output).parent_path(); !dir.empty()) {
        fs::create_directories(dir, ec);
        if (ec) {
          finish(i, TaskResult::Status::failed, dir.string() + ": cannot create the output directory: " + ec.message());
          continue;
        }
      }
      Child c;
      c.task = i;
      c.output = t.output;
      c.start = Clock::now();
      if (auto error = spawn(options.executable, t, c)) {
        const int code = c.reaped && WIFEXITED(c.status) ? WEXITSTATUS(c.status) : 0;
        finish(i, TaskResult::Status::failed, *error, code);
        continue;
      }
      state[i] = State::running;
      running.children.push_back(std::move(c));
    }
  };

  const auto child_ended = [&](Child& c) {
    const Task& t = tasks[c.task];
    const double seconds = std::chrono::duration<double>(Clock::now() - c.start).count();
    remove_stale_temporaries(t.output, c.pid);  // whatever it left half-written
    const bool exited = WIFEXITED(c.status), signalled = WIFSIGNALED(c.status);
    const int code = exited ? WEXITSTATUS(c.status) : signalled ? 128 + WTERMSIG(c.status) : 0;
    if (c.tail.size() > kStderrTail) c.tail.erase(0, c.tail.size() - kStderrTail);
    const std::string line = last_line(c.tail);
    std::error_code ec;
    if (exited && code == 0) {
      if (fs::exists(t.output, ec))
        finish(c.task, TaskResult::Status::done, "", 0, seconds);
      else
        finish(c.task, TaskResult::Status::failed, t.output + ": not written (the command exited 0)", 0, seconds);
      return;
    }
    std::string error;
    if (c.interrupted)
      error = "interrupted";
    else if (signalled)
      error = "killed by signal " + std::to_string(WTERMSIG(c.status)) + (line.empty() ? "" : ": " + line);
    else
      error = line.empty() ? "exit code " + std::to_string(code) : line;
    finish(c.task, TaskResult::Status::failed, error, code, seconds);
  };

  while (finished < n) {
    if (!interrupted) start_ready();
    if (finished == n) break;

    std::vector<pollfd> fds{{signals.fd(), POLLIN, 0}};
    bool closing = false;  // a child closed its stderr and is about to be a zombie
    for (const Child& c : running.children)
      if (c.err >= 0)
        fds.push_back({c.err, POLLIN, 0});
      else
        closing = true;
    // The timeout catches children that end while something they started keeps their stderr open.
    ::poll(fds.data(), fds.size(), closing ? 2 : 50);

    for (int sig : signals.take()) {
      if (!interrupted) {
        interrupted = g_interrupted = sig;
        for (Child& c : running.children) {
          c.interrupted = true;
          signal_child(c, SIGTERM);
        }
        for (size_t i = cursor; i < n; ++i)
          if (state[i] == State::pending) finish(i, TaskResult::Status::failed, "interrupted");
      } else {
        for (Child& c : running.children) signal_child(c, SIGKILL);  // asked twice: do not wait
      }
    }

    for (size_t k = 0; k < running.children.size();) {
      Child& c = running.children[k];
      drain(c);
      if (!c.reaped && ::waitpid(c.pid, &c.status, WNOHANG) == c.pid) c.reaped = true;
      if (!c.reaped) {
        ++k;
        continue;
      }
      drain(c);
      if (c.err >= 0) {
        ::close(c.err);  // a process it started holds the pipe; its output is not the task's
        c.err = -1;
      }
      Child ended = std::move(c);
      running.children.erase(running.children.begin() + std::ptrdiff_t(k));
      child_ended(ended);
    }
  }
  return results;
}

int exit_status(const std::vector<TaskResult>& results) {
  if (g_interrupted) return 128 + g_interrupted;
  for (const auto& r : results)
    if (r.status == TaskResult::Status::failed) return 1;
  return 0;
}

nlohmann::json report_json(const std::vector<TaskResult>& results, double wall_seconds) {
  using nlohmann::json;
  size_t done = 0, skipped = 0, failed = 0;
  json list = json::array();
  for (const auto& r : results) {
    switch (r.status) {
      case TaskResult::Status::done: ++done; break;
      case TaskResult::Status::skipped: ++skipped; break;
      case TaskResult::Status::failed: ++failed; break;
    }
    list.push_back({{"job", r.task.job},
                    {"frame", r.task.frame ? json(*r.task.frame) : json(nullptr)},
                    {"output", r.task.output},
                    {"status", to_string(r.status)},
                    {"seconds", r.seconds},
                    {"exit_code", r.exit_code},
                    {"error", r.error},
                    {"argv", r.task.argv}});
  }
  json summary = {{"total", results.size()},
                  {"done", done},
                  {"skipped", skipped},
                  {"failed", failed},
                  {"wall_seconds", wall_seconds}};
  return {{"summary", summary}, {"tasks", list}};
}

}  // namespace barcast::batch
