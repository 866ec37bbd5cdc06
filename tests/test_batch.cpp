// The batch pipeline: frame ranges and patterns, manifests (paths, defaults, errors naming the JSON
// path), task expansion, sharding, the up-to-date check, and running tasks as child processes
// (/bin/sh stands in for barcast).
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "barcast/batch_plan.h"
#include "barcast/batch_run.h"
#include "barcast/error.h"
#include "error_of.h"

namespace fs = std::filesystem;
using namespace barcast::batch;
using Status = TaskResult::Status;

namespace {

/// A fresh directory per test, removed afterwards.
class Scratch {
 public:
  Scratch() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("barcast_batch_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  std::string operator/(const std::string& name) const { return (dir_ / name).string(); }
  const fs::path& path() const { return dir_; }

 private:
  fs::path dir_;
};

void write(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void set_age(const std::string& path, std::chrono::seconds age) {
  fs::last_write_time(path, fs::file_time_type::clock::now() - age);
}

using barcast::testing::error_of;

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// A task run by /bin/sh: `script` sees the output as $0 (execv gets {"/bin/sh", "-c", script, out}).
Task sh_task(const std::string& name, const std::string& script, const std::string& output,
             std::vector<std::string> inputs = {}) {
  Task t;
  t.job = name;
  t.argv = {"-c", script, output};
  t.inputs = std::move(inputs);
  t.output = output;
  return t;
}

RunOptions sh(int jobs = 1) {
  RunOptions o;
  o.executable = "/bin/sh";
  o.jobs = jobs;
  return o;
}

}  // namespace

// ---- Frame ranges

TEST(Frames, GoodSpecs) {
  EXPECT_EQ(parse_frames("7"), (std::vector<int>{7}));
  EXPECT_EQ(parse_frames("1-5"), (std::vector<int>{1, 2, 3, 4, 5}));
  EXPECT_EQ(parse_frames("1-10x3"), (std::vector<int>{1, 4, 7, 10}));
  EXPECT_EQ(parse_frames("1-11x5"), (std::vector<int>{1, 6, 11}));
  EXPECT_EQ(parse_frames("1-3,20,30-40x5"), (std::vector<int>{1, 2, 3, 20, 30, 35, 40}));
  EXPECT_EQ(parse_frames("-5--1"), (std::vector<int>{-5, -4, -3, -2, -1}));
  EXPECT_EQ(parse_frames("-2-1"), (std::vector<int>{-2, -1, 0, 1}));
  EXPECT_EQ(parse_frames("10,1-3, 2,10"), (std::vector<int>{10, 1, 2, 3}));  // order kept, repeats dropped
  EXPECT_EQ(parse_frames("1-1000000").size(), 1000000u);
}

TEST(Frames, BadSpecsNameTheSpecAndItem) {
  const auto bad = [](const std::string& spec) { return error_of([&] { parse_frames(spec); }); };
  EXPECT_EQ(bad(""), "bad frame range \"\": empty");
  EXPECT_EQ(bad("1,,3"), "bad frame range \"1,,3\": empty item at character 3");
  EXPECT_EQ(bad("1-10,"), "bad frame range \"1-10,\": empty item at character 6");
  EXPECT_EQ(bad("1-10x0"), "bad frame range \"1-10x0\": item \"1-10x0\": the step must be positive");
  EXPECT_EQ(bad("5,1-10x-2"), "bad frame range \"5,1-10x-2\": item \"1-10x-2\": the step must be positive");
  EXPECT_EQ(bad("1,10-1"), "bad frame range \"1,10-1\": item \"10-1\": the end is before the start");
  EXPECT_EQ(bad("abc"), "bad frame range \"abc\": item \"abc\": expected N, A-B or A-BxS");
  EXPECT_EQ(bad("1-"), "bad frame range \"1-\": item \"1-\": expected N, A-B or A-BxS");
  EXPECT_EQ(bad("1-5y"), "bad frame range \"1-5y\": item \"1-5y\": expected N, A-B or A-BxS");
  EXPECT_EQ(bad("7x2"), "bad frame range \"7x2\": item \"7x2\": expected N, A-B or A-BxS");
  EXPECT_EQ(bad("1-1000001"), "bad frame range \"1-1000001\": item \"1-1000001\": more than 1000000 frames");
  EXPECT_EQ(bad("1-600000,700000-1300000"),
            "bad frame range \"1-600000,700000-1300000\": item \"700000-1300000\": more than 1000000 frames");
  EXPECT_TRUE(contains(bad("12345678901"), "item \"12345678901\": frame number out of range")) << bad("12345678901");
}

// ---- Frame patterns

TEST(FramePatterns, EveryForm) {
  EXPECT_EQ(expand_frame("smoke.####.vdb", 7), "smoke.0007.vdb");
  EXPECT_EQ(expand_frame("smoke.#.vdb", 7), "smoke.7.vdb");
  EXPECT_EQ(expand_frame("smoke.##.vdb", 123), "smoke.123.vdb");  // wider frames are not cut
  EXPECT_EQ(expand_frame("smoke.%d.vdb", 7), "smoke.7.vdb");
  EXPECT_EQ(expand_frame("smoke.%04d.vdb", 7), "smoke.0007.vdb");
  EXPECT_EQ(expand_frame("smoke.%012d.vdb", 7), "smoke.000000000007.vdb");
  EXPECT_EQ(expand_frame("smoke.$F.vdb", 7), "smoke.7.vdb");
  EXPECT_EQ(expand_frame("smoke.$F4.vdb", 7), "smoke.0007.vdb");
  EXPECT_EQ(expand_frame("smoke.${F}.vdb", 7), "smoke.7.vdb");
  EXPECT_EQ(expand_frame("smoke.${F4}_beauty.exr", 7), "smoke.0007_beauty.exr");
  EXPECT_EQ(expand_frame("$F3/a.##.b.%03d", 5), "005/a.05.b.005");  // every token
}

TEST(FramePatterns, NegativeFramesPadAfterTheSign) {
  EXPECT_EQ(expand_frame("s.####.vdb", -7), "s.-007.vdb");
  EXPECT_EQ(expand_frame("s.%04d.vdb", -7), "s.-007.vdb");
  EXPECT_EQ(expand_frame("s.$F4.vdb", -7), "s.-007.vdb");
  EXPECT_EQ(expand_frame("s.$F.vdb", -7), "s.-7.vdb");
}

TEST(FramePatterns, NotTokens) {
  EXPECT_FALSE(has_frame_token("smoke.vdb"));
  EXPECT_FALSE(has_frame_token("100%.png"));
  EXPECT_FALSE(has_frame_token("a.%4d.png"));  // space padded in printf: not supported
  EXPECT_FALSE(has_frame_token("$FPS.txt"));   // another Houdini variable
  EXPECT_FALSE(has_frame_token("$F4_beauty.exr"));
  EXPECT_FALSE(has_frame_token("${F10}.exr"));
  EXPECT_FALSE(has_frame_token("$HIP/a.exr"));
  EXPECT_EQ(expand_frame("$FPS.%4d.$HIP", 3), "$FPS.%4d.$HIP");
  for (const char* p : {"a.#.b", "a.%d", "a.%03d", "$F", "a.$F2.b", "${F}", "${F9}"})
    EXPECT_TRUE(has_frame_token(p)) << p;
}

// ---- Manifests

TEST(Manifest, PathsDefaultsAndOverrides) {
  Scratch s;
  const std::string manifest = s / "shots/m.json";
  write(manifest, R"({
    "defaults": {"args": ["--threads", "2"], "frames": "1-3"},
    "jobs": [
      {"name": "smoke", "step": "render", "input": "smoke.####.vdb", "output": "out/smoke.####.exr",
       "args": ["--res", "64x48"], "inputs": ["lights.json", "../shared/cam.$F4.json"]},
      {"name": "fire", "step": "render", "input": "/abs/fire.$F.vdb", "output": "out/fire.$F.exr", "frames": "10-20x5"},
      {"name": "still", "step": "convert-mesh", "input": "bunny.obj", "output": "./out/../bunny.vdb"}
    ]})");
  const auto jobs = parse_manifest(manifest);
  ASSERT_EQ(jobs.size(), 3u);
  const std::string dir = (s.path() / "shots").string();
  EXPECT_EQ(jobs[0].name, "smoke");
  EXPECT_EQ(jobs[0].input, dir + "/smoke.####.vdb");
  EXPECT_EQ(jobs[0].output, dir + "/out/smoke.####.exr");
  EXPECT_EQ(jobs[0].frames, "1-3");
  EXPECT_EQ(jobs[0].args, (std::vector<std::string>{"--threads", "2", "--res", "64x48"}));
  EXPECT_EQ(jobs[0].inputs, (std::vector<std::string>{dir + "/lights.json", (s.path() / "shared/cam.$F4.json").string()}));
  EXPECT_EQ(jobs[1].input, "/abs/fire.$F.vdb");  // absolute paths stay
  EXPECT_EQ(jobs[1].frames, "10-20x5");
  EXPECT_EQ(jobs[1].args, (std::vector<std::string>{"--threads", "2"}));
  EXPECT_EQ(jobs[2].frames, "");  // the default frames are for animated jobs
  EXPECT_EQ(jobs[2].step, "convert-mesh");
  EXPECT_EQ(jobs[2].output, dir + "/bunny.vdb");

  // A manifest in the current directory keeps its paths as they are.
  const fs::path cwd = fs::current_path();
  fs::current_path(s.path() / "shots");
  const auto here = parse_manifest("m.json");
  fs::current_path(cwd);
  EXPECT_EQ(here[0].input, "smoke.####.vdb");
  EXPECT_EQ(here[2].output, "bunny.vdb");
}

TEST(Manifest, ErrorsNameTheFileAndJsonPath) {
  Scratch s;
  const std::string m = s / "m.json";
  const auto error = [&](const std::string& text) {
    write(m, text);
    return error_of([&] { parse_manifest(m); });
  };
  const std::string job = R"("name": "a", "step": "render", "input": "a.####.vdb", "output": "a.####.exr", "frames": "1-2")";
  const auto one = [&](const std::string& extra) { return R"({"jobs": [{)" + job + extra + "}]}"; };
  ASSERT_EQ(error(one("")), "NO ERROR");

  EXPECT_EQ(error(R"({"jobs": [{)" + job + R"(}], "job": 1})"),
            m + ": (root).job: unknown field (expected one of: defaults, jobs)");
  EXPECT_TRUE(contains(error(one(R"(, "fraems": "1")")), m + ": (root).jobs[0].fraems: unknown field (expected one of: ")) << error(one(R"(, "fraems": "1")"));
  EXPECT_EQ(error(R"({"jobs": [{)" + job + R"(}, {"name": "b", "step": "render", "input": "b.vdb", "output": "b.exr", "args": ["--res", 64]}]})"),
            m + ": (root).jobs[1].args[1]: expected a string");
  EXPECT_EQ(error(one(R"(, "args": "--res 64x48")")), m + ": (root).jobs[0].args: expected an array of strings");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "paint", "input": "a.vdb", "output": "a.exr"}]})"),
            m + ": (root).jobs[0].step: unknown step \"paint\" (expected one of: render, convert-mesh, convert-volume)");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.vdb", "output": "a.exr", "frames": "1-2"}]})"),
            m + ": (root).jobs[0].input: has no frame token (####, %04d, $F4 or ${F4}) but the job has frames \"1-2\"");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.$F.vdb", "output": "a.exr", "frames": "1-2"}]})"),
            m + ": (root).jobs[0].output: has no frame token (####, %04d, $F4 or ${F4}) but the job has frames \"1-2\"");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.vdb", "output": "a.%04d.exr"}]})"),
            m + ": (root).jobs[0].output: has a frame token but the job has no frames (set \"frames\" in the job or in \"defaults\")");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.vdb", "output": "a.exr", "inputs": ["l.$F.json"]}]})"),
            m + ": (root).jobs[0].inputs[0]: has a frame token but the job has no frames");
  EXPECT_EQ(error(R"({"jobs": [{)" + job + R"(}, {"name": "b", "step": "render", "input": "b.#.vdb", "output": "b.#.exr", "frames": "1-x"}]})"),
            m + ": (root).jobs[1].frames: bad frame range \"1-x\": item \"1-x\": expected N, A-B or A-BxS");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.#.vdb", "output": "a.#.exr", "frames": 12}]})"),
            m + ": (root).jobs[0].frames: expected a frame range string such as \"1-240x2\"");
  EXPECT_EQ(error(R"({"defaults": {"frames": "3-1"}, "jobs": [{"name": "a", "step": "render", "input": "a.vdb", "output": "a.exr"}]})"),
            m + ": (root).defaults.frames: bad frame range \"3-1\": item \"3-1\": the end is before the start");
  EXPECT_EQ(error(R"({"defaults": {"threads": 2}, "jobs": []})"),
            m + ": (root).defaults.threads: unknown field (expected one of: args, frames)");
  EXPECT_EQ(error(R"({"jobs": []})"), m + ": (root).jobs: expected at least one job");
  EXPECT_EQ(error(R"({"jobs": {}})"), m + ": (root).jobs: expected an array of jobs");
  EXPECT_EQ(error(R"({})"), m + ": (root): missing field \"jobs\"");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.vdb"}]})"),
            m + ": (root).jobs[0]: missing field \"output\"");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "", "output": "a.exr"}]})"),
            m + ": (root).jobs[0].input: expected a non-empty string");
  EXPECT_EQ(error(R"({"jobs": [{"name": "a", "step": "render", "input": "a.vdb", "output": "a.exr"},
                               {"name": "a", "step": "render", "input": "b.vdb", "output": "b.exr"}]})"),
            m + ": (root).jobs[1].name: \"a\" is already the name of (root).jobs[0]");
  EXPECT_EQ(error(R"({"jobs": [1]})"), m + ": (root).jobs[0]: expected an object");
  EXPECT_TRUE(contains(error(R"({"jobs": [)"), m + ": parse error at line 1")) << error(R"({"jobs": [)");
  EXPECT_EQ(error_of([&] { parse_manifest(s / "none.json"); }), s / "none.json" + ": cannot open file");
}

// ---- Tasks

TEST(Expand, ArgvForEveryStepAndFrame) {
  std::vector<Job> jobs(3);
  jobs[0] = {"smoke", "render", "s.####.vdb", "out/s.####.exr", "2,1", {"--res", "8x8", "--stats", "st.$F.json"}, {"l.json", "cam.#.json"}};
  jobs[1] = {"mesh", "convert-mesh", "bunny.obj", "bunny.vdb", "", {"--voxel", "0.01"}, {}};
  jobs[2] = {"vol", "convert-volume", "d.%03d.raw", "d.%03d.vdb", "5", {}, {}};
  const auto tasks = expand(jobs);
  ASSERT_EQ(tasks.size(), 4u);
  EXPECT_EQ(tasks[0].job, "smoke");
  EXPECT_EQ(tasks[0].frame, 2);
  EXPECT_EQ(tasks[0].argv, (std::vector<std::string>{"render", "s.0002.vdb", "-o", "out/s.0002.exr", "--res", "8x8", "--stats", "st.2.json", "-q"}));
  EXPECT_EQ(tasks[0].inputs, (std::vector<std::string>{"s.0002.vdb", "l.json", "cam.2.json"}));
  EXPECT_EQ(tasks[0].output, "out/s.0002.exr");
  EXPECT_EQ(tasks[1].frame, 1);
  EXPECT_EQ(tasks[1].output, "out/s.0001.exr");
  EXPECT_FALSE(tasks[2].frame.has_value());
  EXPECT_EQ(tasks[2].argv, (std::vector<std::string>{"convert", "mesh", "bunny.obj", "bunny.vdb", "--voxel", "0.01", "-q"}));
  EXPECT_EQ(tasks[3].argv, (std::vector<std::string>{"convert", "volume", "d.005.raw", "d.005.vdb", "-q"}));
  EXPECT_EQ(describe(tasks[1]), "job \"smoke\" frame 1");
  EXPECT_EQ(describe(tasks[2]), "job \"mesh\"");
}

TEST(Expand, DuplicateOutputsNameBothTasks) {
  std::vector<Job> jobs = {{"a", "render", "a.#.vdb", "out/x.#.exr", "1-3", {}, {}},
                           {"b", "render", "b.$F.vdb", "out/./x.$F.exr", "3-4", {}, {}}};
  EXPECT_EQ(error_of([&] { expand(jobs); }), "out/./x.3.exr: written by job \"a\" frame 3 and by job \"b\" frame 3");
  jobs = {{"c", "convert-volume", "x.vdb", "x.vdb", "", {}, {}}};
  EXPECT_EQ(error_of([&] { expand(jobs); }), "x.vdb: is both an input and the output of job \"c\"");
  // Jobs built by hand get the manifest's checks.
  jobs = {{"d", "render", "d.vdb", "d.####.exr", "", {}, {}}};
  EXPECT_EQ(error_of([&] { expand(jobs); }),
            "job \"d\": output has a frame token but the job has no frames (set \"frames\" in the job or in \"defaults\")");
  jobs = {{"e", "draw", "e.vdb", "e.exr", "", {}, {}}};
  EXPECT_EQ(error_of([&] { expand(jobs); }), "job \"e\": unknown step \"draw\"");
}

// ---- Sharding

TEST(Shard, PartitionsDeterministically) {
  std::vector<Job> jobs = {{"a", "render", "a.#.vdb", "a.#.exr", "1-7", {}, {}}, {"b", "render", "b.vdb", "b.exr", "", {}, {}},
                           {"c", "render", "c.#.vdb", "c.#.exr", "1-3", {}, {}}};
  const auto tasks = expand(jobs);
  ASSERT_EQ(tasks.size(), 11u);
  for (int count : {1, 2, 3, 4, 11, 20}) {
    std::multiset<std::string> all;
    for (int index = 0; index < count; ++index) {
      const auto mine = shard(tasks, index, count);
      const auto again = shard(tasks, index, count);
      ASSERT_EQ(mine.size(), again.size());
      for (size_t k = 0; k < mine.size(); ++k) {
        EXPECT_EQ(mine[k].output, again[k].output);
        EXPECT_EQ(mine[k].output, tasks[size_t(index) + k * size_t(count)].output);  // task k*count+index
        all.insert(mine[k].output);
      }
    }
    EXPECT_EQ(all.size(), tasks.size()) << count;  // union is everything, no task twice
    for (const auto& t : tasks) EXPECT_EQ(all.count(t.output), 1u);
  }
  EXPECT_TRUE(contains(error_of([&] { shard(tasks, 3, 3); }), "bad shard 3/3"));
}

TEST(Shard, ParseShard) {
  EXPECT_EQ(parse_shard("0/1").index, 0);
  EXPECT_EQ(parse_shard("3/8").index, 3);
  EXPECT_EQ(parse_shard("3/8").count, 8);
  EXPECT_EQ(error_of([] { parse_shard("4/4"); }),
            "bad shard \"4/4\": the index must be in 0..3 (shards are numbered from 0, like Slurm --array=0-3 and Kubernetes completion indexes)");
  EXPECT_EQ(error_of([] { parse_shard("0/0"); }), "bad shard \"0/0\": the shard count must be at least 1");
  EXPECT_EQ(error_of([] { parse_shard("-1/4"); }), "bad shard \"-1/4\": expected I/N with non-negative integers, e.g. 0/4");
  EXPECT_EQ(error_of([] { parse_shard("a/b"); }), "bad shard \"a/b\": expected I/N with non-negative integers, e.g. 0/4");
  EXPECT_EQ(error_of([] { parse_shard("2"); }), "bad shard \"2\": expected I/N, e.g. 0/4");
}

// ---- Up to date

TEST(UpToDate, ComparesModificationTimes) {
  Scratch s;
  Task t;
  t.inputs = {s / "in.vdb", s / "lights.json"};
  t.output = s / "out.exr";
  write(t.inputs[0], "in");
  write(t.inputs[1], "l");
  EXPECT_FALSE(up_to_date(t));  // no output
  write(t.output, "out");
  set_age(t.inputs[0], std::chrono::seconds(100));
  set_age(t.inputs[1], std::chrono::seconds(100));
  set_age(t.output, std::chrono::seconds(50));
  EXPECT_TRUE(up_to_date(t));
  set_age(t.inputs[1], std::chrono::seconds(10));  // an extra input changed after the output
  EXPECT_FALSE(up_to_date(t));
  set_age(t.inputs[1], std::chrono::seconds(50));  // a tie is not up to date
  EXPECT_FALSE(up_to_date(t));
  set_age(t.inputs[1], std::chrono::seconds(100));
  ASSERT_TRUE(up_to_date(t));
  fs::remove(t.inputs[0]);  // a missing input is never up to date
  EXPECT_FALSE(up_to_date(t));
}

// ---- Running

TEST(Run, SuccessWritesOutputsAndReport) {
  Scratch s;
  std::vector<Task> tasks;
  for (int i = 0; i < 4; ++i) tasks.push_back(sh_task("w", "echo out > \"$0\"", s / ("sub/o" + std::to_string(i) + ".txt")));
  tasks[0].frame = 1;
  std::vector<size_t> counts;
  RunOptions o = sh(2);
  o.on_finish = [&](const TaskResult&, size_t finished, size_t total) {
    counts.push_back(finished);
    EXPECT_EQ(total, 4u);
  };
  const auto results = run(tasks, o);
  ASSERT_EQ(results.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(results[i].status, Status::done) << results[i].error;
    EXPECT_EQ(results[i].error, "");
    EXPECT_EQ(results[i].task.output, tasks[i].output);
    EXPECT_EQ(read(tasks[i].output), "out\n");  // the output directory was made
  }
  EXPECT_EQ(counts, (std::vector<size_t>{1, 2, 3, 4}));
  EXPECT_EQ(interrupted_signal(), 0);
  EXPECT_EQ(exit_status(results), 0);

  const auto report = report_json(results, 1.5);
  EXPECT_EQ(report["summary"]["total"], 4);
  EXPECT_EQ(report["summary"]["done"], 4);
  EXPECT_EQ(report["summary"]["skipped"], 0);
  EXPECT_EQ(report["summary"]["failed"], 0);
  EXPECT_EQ(report["summary"]["wall_seconds"], 1.5);
  EXPECT_EQ(report["tasks"][0]["frame"], 1);
  EXPECT_TRUE(report["tasks"][1]["frame"].is_null());
  EXPECT_EQ(report["tasks"][2]["output"], tasks[2].output);
  EXPECT_EQ(report["tasks"][2]["status"], "done");
  EXPECT_EQ(report["tasks"][2]["error"], "");
  EXPECT_EQ(report["tasks"][2]["exit_code"], 0);
  EXPECT_EQ(report["tasks"][2]["argv"], nlohmann::json(tasks[2].argv));
  EXPECT_TRUE(report["tasks"][2]["seconds"].is_number());
}

TEST(Run, FailuresKeepTheOthersGoingAndSayWhy) {
  Scratch s;
  std::vector<Task> tasks = {
      sh_task("ok", "echo a > \"$0\"", s / "a.txt"),
      sh_task("bad", "echo progress >&2; printf '  scene.json: (root).objects[3]: bad  \\n\\n  \\n' >&2; exit 3", s / "b.txt"),
      sh_task("quiet", "exit 4", s / "c.txt"),
      sh_task("killed", "echo dying >&2; kill -KILL $$", s / "d.txt"),
      sh_task("lazy", "exit 0", s / "e.txt"),
      sh_task("ok2", "echo f > \"$0\"", s / "f.txt"),
  };
  const auto results = run(tasks, sh(3));
  ASSERT_EQ(results.size(), tasks.size());
  EXPECT_EQ(results[0].status, Status::done);
  EXPECT_EQ(results[1].status, Status::failed);
  EXPECT_EQ(results[1].exit_code, 3);
  EXPECT_EQ(results[1].error, "scene.json: (root).objects[3]: bad");
  EXPECT_EQ(results[2].error, "exit code 4");
  EXPECT_EQ(results[2].exit_code, 4);
  EXPECT_EQ(results[3].status, Status::failed);
  EXPECT_EQ(results[3].error, "killed by signal 9: dying");
  EXPECT_EQ(results[3].exit_code, 128 + 9);
  EXPECT_EQ(results[4].status, Status::failed);
  EXPECT_EQ(results[4].error, s / "e.txt" + ": not written (the command exited 0)");
  EXPECT_EQ(results[5].status, Status::done);
  EXPECT_EQ(read(s / "f.txt"), "f\n");
  EXPECT_EQ(exit_status(results), 1);
  const auto report = report_json(results, 0);
  EXPECT_EQ(report["summary"]["failed"], 4);
  EXPECT_EQ(report["summary"]["done"], 2);
  EXPECT_EQ(report["tasks"][1]["status"], "failed");
  EXPECT_EQ(report["tasks"][1]["error"], "scene.json: (root).objects[3]: bad");
}

TEST(Run, ResultsInTaskOrderWhateverFinishesFirst) {
  Scratch s;
  std::vector<Task> tasks;
  // The first task sleeps, so with 3 slots the others pass it.
  for (int i = 0; i < 6; ++i)
    tasks.push_back(sh_task("t" + std::to_string(i), (i == 0 ? "sleep 1; " : "") + std::string("echo $0 > \"$0\""),
                            s / ("o" + std::to_string(i) + ".txt")));
  std::vector<std::string> finish_order;
  RunOptions o = sh(3);
  o.on_finish = [&](const TaskResult& r, size_t, size_t) { finish_order.push_back(r.task.job); };
  const auto results = run(tasks, o);
  ASSERT_EQ(results.size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(results[i].task.job, tasks[i].job);
    EXPECT_EQ(results[i].status, Status::done) << results[i].error;
    EXPECT_GT(results[i].seconds, 0.0);
  }
  ASSERT_EQ(finish_order.size(), 6u);
  EXPECT_NE(finish_order.front(), "t0");  // t0 ran alongside t1 and t2, which end at once
}

TEST(Run, SkipsUpToDateTasksUnlessForced) {
  Scratch s;
  write(s / "in.txt", "in");
  write(s / "out.txt", "old");
  set_age(s / "in.txt", std::chrono::seconds(100));
  const std::vector<Task> tasks = {sh_task("copy", "echo new > \"$0\"", s / "out.txt", {s / "in.txt"})};
  auto results = run(tasks, sh());
  EXPECT_EQ(results[0].status, Status::skipped);
  EXPECT_EQ(results[0].error, "");
  EXPECT_EQ(read(s / "out.txt"), "old");  // not run
  EXPECT_EQ(report_json(results, 0)["summary"]["skipped"], 1);
  RunOptions forced = sh();
  forced.force = true;
  results = run(tasks, forced);
  EXPECT_EQ(results[0].status, Status::done);
  EXPECT_EQ(read(s / "out.txt"), "new\n");
  // An input edited after the output makes it run again.
  set_age(s / "out.txt", std::chrono::seconds(200));
  write(s / "out.txt", "old");
  set_age(s / "out.txt", std::chrono::seconds(200));
  results = run(tasks, sh());
  EXPECT_EQ(results[0].status, Status::done);
  EXPECT_EQ(read(s / "out.txt"), "new\n");
}

TEST(Run, MissingInputFailsWithoutRunning) {
  Scratch s;
  write(s / "here.txt", "x");
  const std::vector<Task> tasks = {
      sh_task("m", "touch \"$0.ran\"; echo x > \"$0\"", s / "out.txt", {s / "here.txt", s / "gone.vdb"}),
      sh_task("n", "echo y > \"$0\"", s / "out2.txt", {s / "here.txt"})};
  const auto results = run(tasks, sh());
  EXPECT_EQ(results[0].status, Status::failed);
  EXPECT_EQ(results[0].error, s / "gone.vdb" + ": missing input");
  EXPECT_EQ(results[0].exit_code, 0);
  EXPECT_FALSE(fs::exists(s / "out.txt.ran"));
  EXPECT_EQ(results[1].status, Status::done);
}

TEST(Run, WaitsForTheTasksMakingItsInputs) {
  Scratch s;
  // Two slots, but "use" needs what "make" writes after a while; "use2" needs a failed task's output.
  const std::vector<Task> tasks = {
      sh_task("make", "sleep 0.3; echo made > \"$0\"", s / "mid.txt"),
      sh_task("fail", "exit 1", s / "mid2.txt"),
      sh_task("use", "cat \"$(dirname \"$0\")/mid.txt\" > \"$0\"", s / "final.txt", {s / "./mid.txt"}),
      sh_task("use2", "echo > \"$0\"", s / "final2.txt", {s / "mid2.txt"}),
  };
  const auto results = run(tasks, sh(2));
  EXPECT_EQ(results[2].status, Status::done) << results[2].error;
  EXPECT_EQ(read(s / "final.txt"), "made\n");
  EXPECT_EQ(results[3].status, Status::failed);
  EXPECT_EQ(results[3].error, s / "mid2.txt" + ": not made (job \"fail\" failed)");
}

TEST(Run, RemovesTemporariesOfDeadProcesses) {
  Scratch s;
  // A pid that surely is dead: a child we waited for.
  const pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  int status;
  ::waitpid(dead, &status, 0);
  const std::string stale = s / (".out.tmp-" + std::to_string(dead) + "-0.txt");
  const std::string live = s / (".out.tmp-" + std::to_string(::getpid()) + "-0.txt");  // ours: alive, kept
  write(stale, "partial");
  write(live, "partial");
  // The second task leaves a temporary under its own pid and is killed: it is removed too.
  const std::vector<Task> tasks = {
      sh_task("a", "echo ok > \"$0\"", s / "out.txt"),
      sh_task("b", "echo partial > \"$(dirname \"$0\")/.b.tmp-$$-0.txt\"; kill -KILL $$", s / "b.txt")};
  const auto results = run(tasks, sh());
  EXPECT_EQ(results[0].status, Status::done);
  EXPECT_EQ(results[1].status, Status::failed);
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_TRUE(fs::exists(live));
  for (const auto& e : fs::directory_iterator(s.path()))
    EXPECT_FALSE(e.path().filename().string().starts_with(".b.tmp-")) << e.path();
}

TEST(Run, CannotRunTheExecutable) {
  Scratch s;
  RunOptions o;
  o.executable = s / "no-such-barcast";
  const auto results = run({sh_task("x", "", s / "x.txt")}, o);
  EXPECT_EQ(results[0].status, Status::failed);
  EXPECT_EQ(results[0].error, "cannot run " + o.executable + ": No such file or directory");
  EXPECT_EQ(results[0].exit_code, 127);
  o.jobs = 0;
  EXPECT_EQ(error_of([&] { run({}, o); }), "batch: jobs must be at least 1, not 0");
}

namespace {
volatile sig_atomic_t g_test_handler_calls = 0;
void test_handler(int) { g_test_handler_calls = g_test_handler_calls + 1; }
}  // namespace

TEST(Run, InterruptedBySigterm) {
  Scratch s;
  // Our own handler first, to see that run() puts it back.
  struct sigaction mine {}, old_term {}, now {};
  mine.sa_handler = test_handler;
  sigemptyset(&mine.sa_mask);
  ASSERT_EQ(::sigaction(SIGTERM, &mine, &old_term), 0);

  // With two slots, a task sleeps while the second sends SIGTERM to the batch (its parent: this
  // process); the third never starts.
  const std::vector<Task> tasks = {
      sh_task("sleeper", "sleep 20; echo late > \"$0\"", s / "s.txt"),
      sh_task("victim", "sleep 0.2; kill -TERM $PPID; sleep 20; echo late > \"$0\"", s / "a.txt"),
      sh_task("never", "echo x > \"$0\"", s / "b.txt")};
  const auto t0 = std::chrono::steady_clock::now();
  const auto results = run(tasks, sh(2));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  ::sigaction(SIGTERM, nullptr, &now);
  EXPECT_EQ(now.sa_handler, &test_handler);
  ::sigaction(SIGTERM, &old_term, nullptr);
  EXPECT_EQ(g_test_handler_calls, 0);  // run() handled it, not the previous handler

  EXPECT_LT(seconds, 10.0);  // the sleeping child was stopped
  EXPECT_EQ(interrupted_signal(), SIGTERM);
  EXPECT_EQ(exit_status(results), 128 + SIGTERM);
  for (int i : {0, 1}) {
    EXPECT_EQ(results[i].status, Status::failed);
    EXPECT_EQ(results[i].error, "interrupted");
    EXPECT_EQ(results[i].exit_code, 128 + SIGTERM);  // stopped by the batch's SIGTERM
  }
  EXPECT_EQ(results[2].status, Status::failed);
  EXPECT_EQ(results[2].error, "interrupted");
  EXPECT_EQ(results[2].exit_code, 0);  // never ran
  EXPECT_FALSE(fs::exists(s / "s.txt"));
  EXPECT_FALSE(fs::exists(s / "a.txt"));
  EXPECT_FALSE(fs::exists(s / "b.txt"));

  // The next run starts clean.
  const auto again = run({sh_task("ok", "echo > \"$0\"", s / "c.txt")}, sh());
  EXPECT_EQ(interrupted_signal(), 0);
  EXPECT_EQ(again[0].status, Status::done);
}
