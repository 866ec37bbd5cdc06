#include "batch_plan.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "error.h"
#include "json_file.h"

namespace barcast::batch {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// ---- Frame ranges

constexpr long long kMaxFrames = 1000000;

[[noreturn]] void bad_range(const std::string& spec, const std::string& item, const std::string& what) {
  std::string message = "bad frame range \"" + spec + "\": ";
  if (!item.empty()) message += "item \"" + item + "\": ";
  throw Error(message + what);
}

std::string trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

/// An optionally negative decimal at `pos`, advancing it; nullopt if there is none. At most 9
/// digits, so it fits an int and end - start cannot overflow a long long.
std::optional<long long> read_number(const std::string& s, size_t& pos, bool& too_long) {
  size_t p = pos;
  if (p < s.size() && s[p] == '-') ++p;
  const size_t digits = p;
  while (p < s.size() && s[p] >= '0' && s[p] <= '9') ++p;
  if (p == digits) return std::nullopt;
  if (p - digits > 9) too_long = true;
  const long long v = too_long ? 0 : std::stoll(s.substr(pos, p - pos));
  pos = p;
  return v;
}

// ---- Frame tokens

/// A frame token found in a pattern: [pos, pos + length) is replaced by the frame padded to width
/// (0: unpadded).
struct Token {
  size_t pos, length;
  int width;
};

bool identifier_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
}

/// The token starting at `i`, if one does.
std::optional<Token> token_at(const std::string& s, size_t i) {
  const size_t n = s.size();
  const auto digit19 = [&](size_t k) { return k < n && s[k] >= '1' && s[k] <= '9'; };
  if (s[i] == '#') {
    size_t e = i;
    while (e < n && s[e] == '#') ++e;
    return Token{i, e - i, int(e - i)};
  }
  if (s[i] == '%') {
    if (i + 1 < n && s[i + 1] == 'd') return Token{i, 2, 0};
    // %0Nd with N of one or two digits.
    if (i + 1 < n && s[i + 1] == '0') {
      size_t e = i + 2;
      while (e < n && e < i + 4 && s[e] >= '0' && s[e] <= '9') ++e;
      if (e > i + 2 && e < n && s[e] == 'd') {
        const int width = std::stoi(s.substr(i + 2, e - i - 2));
        if (width > 0) return Token{i, e + 1 - i, width};
      }
    }
    return std::nullopt;
  }
  if (s[i] == '$' && i + 1 < n) {
    if (s[i + 1] == 'F') {
      size_t e = i + 2;
      int width = 0;
      if (digit19(e)) width = s[e++] - '0';
      // Houdini reads the longest variable name: $FPS and $F4_x are other variables.
      if (e < n && identifier_char(s[e])) return std::nullopt;
      return Token{i, e - i, width};
    }
    if (s[i + 1] == '{' && i + 2 < n && s[i + 2] == 'F') {
      size_t e = i + 3;
      int width = 0;
      if (digit19(e)) width = s[e++] - '0';
      if (e < n && s[e] == '}') return Token{i, e + 1 - i, width};
    }
  }
  return std::nullopt;
}

std::vector<Token> tokens(const std::string& s) {
  std::vector<Token> found;
  for (size_t i = 0; i < s.size();) {
    if (auto t = token_at(s, i)) {
      found.push_back(*t);
      i += t->length;
    } else {
      ++i;
    }
  }
  return found;
}

std::string padded(int frame, int width) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%0*d", width, frame);
  return buffer;
}

// ---- Manifest

/// A JSON value with its path, so every complaint says where it is.
struct At {
  const json& j;
  std::string path;
  const std::string& source;

  [[noreturn]] void fail(const std::string& what) const { throw Error(source + ": " + path + ": " + what); }
  At operator[](const std::string& key) const { return At{j.at(key), path + "." + key, source}; }
  At at(size_t i) const { return At{j.at(i), path + "[" + std::to_string(i) + "]", source}; }
  bool has(const std::string& key) const { return j.contains(key); }

  void expect_object(const std::set<std::string>& allowed) const {
    if (!j.is_object()) fail("expected an object");
    for (auto it = j.begin(); it != j.end(); ++it)
      if (!allowed.count(it.key())) {
        std::string list;
        for (const auto& k : allowed) list += (list.empty() ? "" : ", ") + k;
        At{it.value(), path + "." + it.key(), source}.fail("unknown field (expected one of: " + list + ")");
      }
  }
  std::string string(bool allow_empty = false) const {
    if (!j.is_string()) fail("expected a string");
    std::string s = j.get<std::string>();
    if (s.empty() && !allow_empty) fail("expected a non-empty string");
    return s;
  }
  std::vector<std::string> strings() const {
    if (!j.is_array()) fail("expected an array of strings");
    std::vector<std::string> out;
    for (size_t i = 0; i < j.size(); ++i) {
      if (!j[i].is_string()) at(i).fail("expected a string");
      out.push_back(j[i].get<std::string>());
    }
    return out;
  }
  std::string frames() const {
    if (!j.is_string()) fail("expected a frame range string such as \"1-240x2\"");
    const std::string spec = j.get<std::string>();
    try {
      parse_frames(spec);
    } catch (const Error& e) {
      fail(e.what());
    }
    return spec;
  }
};

std::string resolve(const fs::path& base, const std::string& path) {
  if (path.empty()) return path;
  const fs::path p = fs::path(path).is_absolute() ? fs::path(path) : base / path;
  return p.lexically_normal().string();
}

const char* kTokenExamples = "####, %04d, $F4 or ${F4}";

/// The frame-token consistency of a job, reported through `fail(field, what)`.
template <class Fail>
void check_tokens(const Job& job, Fail&& fail) {
  const bool framed = !job.frames.empty();
  const std::pair<const char*, const std::string*> fields[] = {{"input", &job.input}, {"output", &job.output}};
  for (const auto& [field, value_ptr] : fields) {
    const std::string& value = *value_ptr;
    if (framed && !has_frame_token(value))
      fail(field, std::string("has no frame token (") + kTokenExamples + ") but the job has frames \"" + job.frames +
                      "\"");
    if (!framed && has_frame_token(value))
      fail(field, "has a frame token but the job has no frames (set \"frames\" in the job or in \"defaults\")");
  }
  if (!framed)
    for (size_t i = 0; i < job.inputs.size(); ++i)
      if (has_frame_token(job.inputs[i]))
        fail("inputs[" + std::to_string(i) + "]", "has a frame token but the job has no frames");
}

Job parse_job(const At& a, const std::vector<std::string>& default_args, const std::string& default_frames,
              const fs::path& base) {
  a.expect_object({"name", "step", "input", "output", "frames", "args", "inputs"});
  for (const char* key : {"name", "step", "input", "output"})
    if (!a.has(key)) a.fail(std::string("missing field \"") + key + "\"");
  Job job;
  job.name = a["name"].string();
  job.step = a["step"].string();
  const auto& known = steps();
  if (std::find(known.begin(), known.end(), job.step) == known.end()) {
    std::string list;
    for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
    a["step"].fail("unknown step \"" + job.step + "\" (expected one of: " + list + ")");
  }
  job.input = resolve(base, a["input"].string());
  job.output = resolve(base, a["output"].string());
  job.args = default_args;
  if (a.has("args"))
    for (auto& arg : a["args"].strings()) job.args.push_back(std::move(arg));
  if (a.has("inputs"))
    for (const auto& in : a["inputs"].strings()) {
      if (in.empty()) a["inputs"].fail("expected non-empty strings");
      job.inputs.push_back(resolve(base, in));
    }
  if (a.has("frames"))
    job.frames = a["frames"].frames();
  else if (has_frame_token(job.input) || has_frame_token(job.output))
    job.frames = default_frames;  // the default is for the animated jobs; stills stay stills
  check_tokens(job, [&](const std::string& field, const std::string& what) {
    // A field of the job, or frames that came from the defaults.
    const std::string where = a.path + "." + field;
    throw Error(a.source + ": " + where + ": " + what);
  });
  return job;
}

}  // namespace

// ---- Frames

std::vector<int> parse_frames(const std::string& spec) {
  std::vector<int> frames;
  std::unordered_set<int> seen;
  long long total = 0;
  if (trim(spec).empty()) bad_range(spec, "", "empty");
  size_t start = 0;
  while (true) {
    const size_t comma = spec.find(',', start);
    const std::string raw = spec.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const std::string item = trim(raw);
    if (item.empty()) bad_range(spec, "", "empty item at character " + std::to_string(start + 1));
    const std::string form = "expected N, A-B or A-BxS";
    size_t pos = 0;
    bool too_long = false;
    auto first = read_number(item, pos, too_long);
    if (!first) bad_range(spec, item, form);
    long long last = *first, step = 1;
    if (pos < item.size() && item[pos] == '-') {
      ++pos;
      auto second = read_number(item, pos, too_long);
      if (!second) bad_range(spec, item, form);
      last = *second;
      if (pos < item.size() && item[pos] == 'x') {
        ++pos;
        auto s = read_number(item, pos, too_long);
        if (!s) bad_range(spec, item, form);
        step = *s;
      }
    }
    if (pos != item.size()) bad_range(spec, item, form);
    if (too_long) bad_range(spec, item, "frame number out of range (at most 9 digits)");
    if (step <= 0) bad_range(spec, item, "the step must be positive");
    if (last < *first) bad_range(spec, item, "the end is before the start");
    const long long count = (last - *first) / step + 1;
    total += count;
    if (total > kMaxFrames) bad_range(spec, item, "more than " + std::to_string(kMaxFrames) + " frames");
    for (long long f = *first; f <= last; f += step)
      if (seen.insert(int(f)).second) frames.push_back(int(f));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return frames;
}

bool has_frame_token(const std::string& pattern) { return !tokens(pattern).empty(); }

std::string expand_frame(const std::string& pattern, int frame) {
  std::string out;
  size_t copied = 0;
  for (const Token& t : tokens(pattern)) {
    out.append(pattern, copied, t.pos - copied);
    out += padded(frame, t.width);
    copied = t.pos + t.length;
  }
  out.append(pattern, copied, std::string::npos);
  return out;
}

// ---- Jobs

const std::vector<std::string>& steps() {
  static const std::vector<std::string> known = {"render", "convert-mesh", "convert-volume"};
  return known;
}

std::vector<Job> parse_manifest(const std::string& path) {
  const json doc = read_json_file(path);
  const fs::path base = fs::path(path).parent_path();
  const At root{doc, "(root)", path};
  root.expect_object({"defaults", "jobs"});
  std::vector<std::string> default_args;
  std::string default_frames;
  if (root.has("defaults")) {
    const At d = root["defaults"];
    d.expect_object({"args", "frames"});
    if (d.has("args")) default_args = d["args"].strings();
    if (d.has("frames")) default_frames = d["frames"].frames();
  }
  if (!root.has("jobs")) root.fail("missing field \"jobs\"");
  const At jobs = root["jobs"];
  if (!jobs.j.is_array()) jobs.fail("expected an array of jobs");
  if (jobs.j.empty()) jobs.fail("expected at least one job");
  std::vector<Job> out;
  std::map<std::string, std::string> names;  // name -> JSON path of the job that has it
  for (size_t i = 0; i < jobs.j.size(); ++i) {
    const At a = jobs.at(i);
    Job job = parse_job(a, default_args, default_frames, base);
    if (auto [it, fresh] = names.emplace(job.name, a.path); !fresh)
      a["name"].fail("\"" + job.name + "\" is already the name of " + it->second);
    out.push_back(std::move(job));
  }
  return out;
}

void check_job(const Job& job, const std::string& where) {
  const auto fail = [&](const std::string& what) { throw Error(where + ": " + what); };
  const auto& known = steps();
  if (std::find(known.begin(), known.end(), job.step) == known.end()) fail("unknown step \"" + job.step + "\"");
  if (job.input.empty()) fail("no input");
  if (job.output.empty()) fail("no output");
  if (!job.frames.empty()) {
    try {
      parse_frames(job.frames);
    } catch (const Error& e) {
      fail(e.what());
    }
  }
  check_tokens(job, [&](const std::string& field, const std::string& what) { fail(field + " " + what); });
}

std::string describe(const Task& task) {
  std::string s = "job \"" + task.job + "\"";
  if (task.frame) s += " frame " + std::to_string(*task.frame);
  return s;
}

std::vector<Task> expand(const std::vector<Job>& jobs) {
  std::vector<Task> tasks;
  for (const Job& job : jobs) {
    check_job(job, "job \"" + job.name + "\"");
    std::vector<std::optional<int>> frames;
    if (job.frames.empty())
      frames.push_back(std::nullopt);
    else
      for (int f : parse_frames(job.frames)) frames.push_back(f);
    for (const auto& frame : frames) {
      const auto at = [&](const std::string& s) { return frame ? expand_frame(s, *frame) : s; };
      Task t;
      t.job = job.name;
      t.frame = frame;
      t.output = at(job.output);
      t.inputs.push_back(at(job.input));
      for (const auto& in : job.inputs) t.inputs.push_back(at(in));
      const std::string& in = t.inputs.front();
      if (job.step == "render")
        t.argv = {"render", in, "-o", t.output};
      else if (job.step == "convert-mesh")
        t.argv = {"convert", "mesh", in, t.output};
      else
        t.argv = {"convert", "volume", in, t.output};
      for (const auto& arg : job.args) t.argv.push_back(at(arg));
      t.argv.push_back("-q");
      tasks.push_back(std::move(t));
    }
  }
  // Outputs are compared as normalized paths, so "out/./a.exr" and "out/a.exr" collide.
  const auto key = [](const std::string& p) { return fs::path(p).lexically_normal().string(); };
  std::map<std::string, size_t> writer;
  for (size_t i = 0; i < tasks.size(); ++i) {
    const Task& t = tasks[i];
    for (const auto& in : t.inputs)
      if (key(in) == key(t.output)) throw Error(t.output + ": is both an input and the output of " + describe(t));
    if (auto [it, fresh] = writer.emplace(key(t.output), i); !fresh)
      throw Error(t.output + ": written by " + describe(tasks[it->second]) + " and by " + describe(t));
  }
  return tasks;
}

// ---- Sharding

Shard parse_shard(const std::string& spec) {
  const auto fail = [&](const std::string& what) -> Shard {
    throw Error("bad shard \"" + spec + "\": " + what);
  };
  const size_t slash = spec.find('/');
  if (slash == std::string::npos) return fail("expected I/N, e.g. 0/4");
  const auto number = [](const std::string& s) -> std::optional<int> {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
    return std::stoi(s);
  };
  const auto index = number(spec.substr(0, slash)), count = number(spec.substr(slash + 1));
  if (!index || !count) return fail("expected I/N with non-negative integers, e.g. 0/4");
  if (*count < 1) return fail("the shard count must be at least 1");
  if (*index >= *count)
    return fail("the index must be in 0.." + std::to_string(*count - 1) +
                " (shards are numbered from 0, like Slurm --array=0-" + std::to_string(*count - 1) +
                " and Kubernetes completion indexes)");
  return Shard{*index, *count};
}

std::vector<Task> shard(const std::vector<Task>& tasks, int index, int count) {
  if (count < 1 || index < 0 || index >= count)
    throw Error("bad shard " + std::to_string(index) + "/" + std::to_string(count) + ": expected 0 <= I < N");
  std::vector<Task> mine;
  for (size_t k = size_t(index); k < tasks.size(); k += size_t(count)) mine.push_back(tasks[k]);
  return mine;
}

// ---- Resuming

bool up_to_date(const Task& task) {
  std::error_code ec;
  const auto out_time = fs::last_write_time(task.output, ec);
  if (ec || !fs::is_regular_file(task.output, ec)) return false;
  for (const auto& in : task.inputs) {
    const auto in_time = fs::last_write_time(in, ec);
    if (ec || !(out_time > in_time)) return false;
  }
  return true;
}

}  // namespace barcast::batch
