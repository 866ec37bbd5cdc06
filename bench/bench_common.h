// Small helpers that the bench programs share: clocks, the machine's load, JSON input, medians and
// peak memory. Header-only (every function inline), no barcast headers, so any bench target can use
// it; it needs nlohmann_json on the include path (read_json).
#pragma once

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace barcast::bench {

/// Seconds on the steady clock since its epoch: subtract two readings for a wall time.
inline double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Wall seconds since `t0` on the steady clock.
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The 1, 5 and 15 minute load averages as /proc/loadavg gives them ("0.52 0.58 0.59"), so a
/// report says how busy the machine was; empty fields where the file cannot be read.
inline std::string loadavg() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

/// The JSON document in a file. Throws std::runtime_error "<path>: cannot open file", or
/// nlohmann::json's parse error.
inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open file");
  return nlohmann::json::parse(in);
}

/// RenderStats::tape_length_by_bar_size as a JSON object: {"<bar size>": mean tape length, ...}.
inline nlohmann::json tape_lengths_json(const std::map<int, double>& by_bar_size) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [size, length] : by_bar_size) j[std::to_string(size)] = length;
  return j;
}

/// The median: the middle value, or the mean of the two middle values of an even count. `v` must
/// not be empty.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The upper median: element n / 2 of the sorted values (the median for an odd count, the upper of
/// the two middle values for an even one). What bench_fog and bench_levelset report. `v` must not
/// be empty.
inline double upper_median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// ru_maxrss of a getrusage or wait4 result (KiB on Linux) in MiB.
inline double max_rss_mb(const rusage& u) { return double(u.ru_maxrss) / 1024.0; }

/// This process's peak resident set so far, in MiB.
inline double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return max_rss_mb(u);
}

}  // namespace barcast::bench
