#pragma once
/// Planning a batch (`barcast batch`, docs/batch.md): which barcast commands to run, for which
/// frames, and which of them are already done. Pure: nothing here starts a process.
///
/// A manifest lists *jobs* (a step, an input and an output pattern, frames, extra arguments); a job
/// expands to one *task* per frame, each the argv of one barcast command. Tasks are split among
/// machines by deterministic round robin (`shard`), so every machine of a Slurm job array or a
/// Kubernetes Indexed Job computes the same list and takes its own share without talking to the
/// others. Resuming is make-like: a task whose output is newer than all its inputs is up to date.
#include <optional>
#include <string>
#include <vector>

namespace barcast::batch {

// ---- Frames

/// Parses a VFX frame range: "7", "1-240", "1-240x2" (every 2nd), comma lists such as
/// "1-10,20,30-40x5", negative frames as in Nuke ("-5--1"). Frames come out in the order given,
/// a repeated frame only at its first occurrence. Throws barcast::Error naming the spec and the bad
/// item (empty item, step <= 0, end before start, not a number, more than 1,000,000 frames); the
/// caller prefixes where the spec came from.
std::vector<int> parse_frames(const std::string& spec);

/// Whether `pattern` has a frame token: a run of '#' (the width is the number of #s), printf "%d"
/// or "%0Nd", Houdini "$F" / "$FN" (N = 1..9 is the width) or "${F}" / "${FN}". As in Houdini, "$F"
/// directly followed by a letter, digit or '_' is another variable ($FPS, $FF) and not a token.
bool has_frame_token(const std::string& pattern);

/// `pattern` with every frame token replaced by `frame`, zero padded to the token's width; the
/// sign counts in the width, as in printf ("####" with -7 is "-007").
std::string expand_frame(const std::string& pattern, int frame);

// ---- Jobs and tasks

/// One line of work: `step` applied to `input` giving `output` for every frame of `frames` (none
/// if `frames` is empty). `input`, `output` and `inputs` may be frame patterns; `args` too (a
/// per-frame "--stats out/stats.####.json"). `inputs` are further files the result depends on
/// (lights, meshes referenced by a scene): they count for the up-to-date check only.
struct Job {
  std::string name;
  std::string step;  ///< "render", "convert-mesh" or "convert-volume"
  std::string input, output;
  std::string frames;
  std::vector<std::string> args;
  std::vector<std::string> inputs;
};

/// The steps a job can have, in the order docs/batch.md lists them.
const std::vector<std::string>& steps();

/// Reads a manifest (docs/batch.md). Relative paths in input, output and inputs are made relative
/// to the manifest's directory (args are passed as written). Job args follow the default args, job
/// frames replace the default frames, and the default frames apply only to the jobs whose input or
/// output has a frame token. Every error is a barcast::Error naming the manifest and the JSON path:
/// "shots.json: (root).jobs[2].frames: bad frame range ...".
std::vector<Job> parse_manifest(const std::string& path);

/// The checks parse_manifest makes on each job, for jobs built elsewhere (the command line):
/// known step, non-empty input and output, a valid frame range, frame tokens in input and output
/// iff there are frames. Messages start with `where` ("batch: job \"smoke\": ...").
void check_job(const Job& job, const std::string& where);

/// One barcast command: argv is what follows the executable, e.g.
/// {"render", "smoke.0007.vdb", "-o", "out/smoke.0007.exr", "--res", "640x480", "-q"}.
/// `inputs` are the main input first, then the job's extra inputs, all for this frame.
struct Task {
  std::string job;
  std::optional<int> frame;
  std::vector<std::string> argv;
  std::vector<std::string> inputs;
  std::string output;
};

/// The tasks of `jobs`: jobs in order, each job's frames in order. Checks every job (check_job) and
/// that no two tasks write the same file and no task overwrites its own input; those errors name the
/// file and both tasks ("out/a.0001.exr: written by job \"a\" frame 1 and by job \"b\" frame 1").
std::vector<Task> expand(const std::vector<Job>& jobs);

/// "job \"smoke\" frame 7" or "job \"still\"": how messages and reports name a task.
std::string describe(const Task& task);

// ---- Sharding

/// Shard `index` of `count`, numbered from 0 like Kubernetes' JOB_COMPLETION_INDEX and a Slurm
/// array declared --array=0-(N-1).
struct Shard {
  int index = 0;
  int count = 1;
};

/// Parses "I/N" with 0 <= I < N; throws barcast::Error naming the spec.
Shard parse_shard(const std::string& spec);

/// The tasks of shard `index` of `count`: task k (in expand's order) goes to shard k % count, so
/// the shards are disjoint, together are all the tasks, and each machine computes its share alone.
/// Done tasks stay in the list (they are skipped when run), so a resumed shard gets the same tasks.
std::vector<Task> shard(const std::vector<Task>& tasks, int index, int count);

// ---- Resuming

/// Whether `task` need not run: its output exists and is strictly newer than every input (a tie is
/// not up to date, since coarse timestamps could hide an edit made in the same tick). A missing input
/// makes it not up to date, so the run reports the missing file instead of skipping.
bool up_to_date(const Task& task);

}  // namespace barcast::batch
