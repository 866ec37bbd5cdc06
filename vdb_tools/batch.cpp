/// `barcast batch`: a manifest (or one job from the command line) of render and convert steps over
/// frame sequences, run as child barcast processes (lib/barcast/batch_run.h, docs/batch.md).
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "barcast/atomic_file.h"
#include "barcast/batch_plan.h"
#include "barcast/batch_run.h"
#include "barcast/error.h"
#include "commands.h"

namespace barcast::cli {

namespace {

struct BatchArgs {
  std::string manifest, step, input, output, frames, args, shard, report;
  int jobs = 1;
  bool force = false, quiet = false;
};

BatchArgs batch_args;
CLI::App* batch_app = nullptr;
std::string self;  // the barcast executable the tasks run

std::vector<std::string> split_words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> words;
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

}  // namespace

void add_batch_command(CLI::App& app, const char* executable) {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  self = ec ? std::string(executable) : exe.string();
  BatchArgs& a = batch_args;
  batch_app = app.add_subcommand("batch",
                                 "Run render and convert steps over frame sequences from a manifest (docs/batch.md): "
                                 "resumable, fault-tolerant, shardable");
  batch_app->add_option("manifest", a.manifest, "The manifest (.json); or give one job with --step, --input, --output");
  batch_app->add_option("--step", a.step, "One job from the command line: render, convert-mesh or convert-volume");
  batch_app->add_option("--input", a.input, "The job's input pattern (smoke.####.vdb, %04d, $F4)");
  batch_app->add_option("--output", a.output, "The job's output pattern");
  batch_app->add_option("--frames", a.frames, "The job's frames: 1-240, 1-240x2, 1-10,20,30-40");
  batch_app->add_option("--args", a.args, "Arguments for every task of the job, space-separated (\"--res 640x480\")");
  batch_app->add_option("--jobs", a.jobs, "barcast processes at once (default 1); renders then get cores/jobs threads "
                                          "unless their args give --threads")
      ->check(CLI::Range(1, 1024));
  batch_app->add_option("--shard", a.shard, "Run shard I of N (0 <= I < N): task k belongs to shard k % N");
  batch_app->add_flag("--force", a.force, "Run every task, even those whose output is newer than their inputs");
  batch_app->add_option("--report", a.report, "Write the JSON report (per-task status, time, error) to this file");
  batch_app->add_flag("-q,--quiet", a.quiet, "No progress lines on stderr (the summary line stays)");
}

bool batch_command_given() { return batch_app && *batch_app; }

int run_batch_command() {
  const BatchArgs& a = batch_args;
  const auto t0 = std::chrono::steady_clock::now();
  const bool single = !a.step.empty() || !a.input.empty() || !a.output.empty() || !a.frames.empty() || !a.args.empty();
  if (single && !a.manifest.empty())
    throw Error("batch: give a manifest or a job on the command line (--step, --input, --output), not both");
  if (!single && a.manifest.empty()) throw Error("batch: no manifest given (or --step, --input and --output for one job)");
  std::vector<batch::Job> jobs;
  if (single) {
    batch::Job job;
    job.name = a.step.empty() ? "job" : a.step;
    job.step = a.step, job.input = a.input, job.output = a.output, job.frames = a.frames, job.args = split_words(a.args);
    if (job.step.empty()) throw Error("batch: --step is required with --input and --output");
    if (job.input.empty() || job.output.empty()) throw Error("batch: --input and --output are both required with --step");
    jobs.push_back(job);
  } else {
    jobs = batch::parse_manifest(a.manifest);
  }
  std::vector<batch::Task> tasks = batch::expand(jobs);
  if (!a.shard.empty()) {
    const batch::Shard s = batch::parse_shard(a.shard);
    tasks = batch::shard(tasks, s.index, s.count);
  }
  if (!a.report.empty()) check_output_directory(a.report);
  // Renders use every core by default: with several at once, share the cores out.
  if (a.jobs > 1) {
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    const std::string threads = std::to_string(std::max(1u, cores / unsigned(a.jobs)));
    for (batch::Task& t : tasks)
      if (t.argv[0] == "render" && std::find(t.argv.begin(), t.argv.end(), "--threads") == t.argv.end())
        t.argv.insert(t.argv.end() - 1, {"--threads", threads});
  }

  batch::RunOptions options;
  options.executable = self;
  options.jobs = a.jobs;
  options.force = a.force;
  options.on_finish = [&](const batch::TaskResult& r, size_t finished, size_t total) {
    if (a.quiet) return;
    // (The error is shown as the task said it, prefix included; the report drops the prefix.)
    if (r.status == batch::TaskResult::Status::failed && r.error == "interrupted" && r.exit_code == 0) return;
    std::cerr << "barcast batch: [" << finished << "/" << total << "] " << batch::to_string(r.status) << " "
              << batch::describe(r.task) << " -> " << r.task.output;
    if (r.status == batch::TaskResult::Status::done) std::cerr << " (" << r.seconds << " s)";
    if (!r.error.empty()) std::cerr << ": " << r.error;
    std::cerr << "\n";
  };
  std::vector<batch::TaskResult> results = batch::run(tasks, options);
  // The tasks are barcast commands: their last stderr line is "barcast: error: FILE: where: what".
  for (batch::TaskResult& r : results)
    if (r.error.rfind("barcast: error: ", 0) == 0) r.error.erase(0, 16);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!a.report.empty()) write_text_atomically(a.report, batch::report_json(results, wall).dump(2) + "\n");

  size_t done = 0, skipped = 0, failed = 0;
  for (const batch::TaskResult& r : results)
    (r.status == batch::TaskResult::Status::done ? done : r.status == batch::TaskResult::Status::skipped ? skipped : failed)++;
  std::cerr << "barcast batch: " << results.size() << " tasks: " << done << " done, " << skipped << " up to date, " << failed
            << " failed, " << wall << " s";
  if (const int sig = batch::interrupted_signal()) std::cerr << " (interrupted by signal " << sig << ")";
  std::cerr << "\n";
  for (const batch::TaskResult& r : results)
    if (r.status == batch::TaskResult::Status::failed && r.error != "interrupted")
      std::cerr << "barcast batch: failed: " << batch::describe(r.task) << ": " << r.error << "\n";
  return batch::exit_status(results);
}

}  // namespace barcast::cli
