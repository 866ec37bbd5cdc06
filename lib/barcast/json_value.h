#pragma once
/// A JSON value with its path in the document, so every complaint can say where it is
/// ("scene.json: (root).objects[3].radius: expected a positive number"). Internal to the scene
/// readers (scene_json.cpp, texture_json.cpp).
#include <cmath>
#include <initializer_list>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>

#include "error.h"

namespace barcast::detail {

class Value {
 public:
  Value(const nlohmann::json& j, std::string path, const std::string& source) : j_(j), path_(std::move(path)), src_(source) {}

  [[noreturn]] void fail(const std::string& what) const { throw Error(src_ + ": " + path_ + ": " + what); }
  const std::string& path() const { return path_; }
  const std::string& source() const { return src_; }
  const nlohmann::json& raw() const { return j_; }

  bool has(const char* key) const { return j_.is_object() && j_.contains(key); }
  Value operator[](const char* key) const {
    if (!has(key)) fail(std::string("missing field \"") + key + "\"");
    return Value(j_.at(key), path_ + "." + key, src_);
  }
  Value at(size_t i) const { return Value(j_.at(i), path_ + "[" + std::to_string(i) + "]", src_); }
  size_t size() const { return j_.size(); }

  void expect_object(std::initializer_list<const char*> allowed) const {
    expect_keys(std::vector<const char*>(allowed.begin(), allowed.end()));
  }
  /// An object whose keys are all in `allowed` (an unknown key is an error listing them).
  void expect_keys(const std::vector<const char*>& allowed) const {
    if (!j_.is_object()) fail("expected an object");
    std::set<std::string> ok(allowed.begin(), allowed.end());
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!ok.count(it.key())) {
        std::string list;
        for (const auto& k : ok) list += (list.empty() ? "" : ", ") + k;
        Value(it.value(), path_ + "." + it.key(), src_).fail("unknown field (expected one of: " + list + ")");
      }
  }
  const nlohmann::json& array(size_t min_size = 0) const {
    if (!j_.is_array()) fail("expected an array");
    if (j_.size() < min_size) fail("expected at least " + std::to_string(min_size) + " elements");
    return j_;
  }
  double number() const {
    if (!j_.is_number()) fail("expected a number");
    double v = j_.get<double>();
    if (!std::isfinite(v)) fail("expected a finite number");
    return v;
  }
  double positive() const {
    if (!j_.is_number() || !(j_.get<double>() > 0) || !std::isfinite(j_.get<double>())) fail("expected a positive number");
    return j_.get<double>();
  }
  double nonnegative() const {
    if (!j_.is_number() || !(j_.get<double>() >= 0) || !std::isfinite(j_.get<double>()))
      fail("expected a non-negative number");
    return j_.get<double>();
  }
  double in_range(double lo, double hi) const {
    double v = number();
    if (v < lo || v > hi) {
      std::ostringstream s;
      s << "expected a number in [" << lo << ", " << hi << "]";
      fail(s.str());
    }
    return v;
  }
  int integer(int lo, int hi) const {
    if (!j_.is_number_integer()) fail("expected an integer");
    long long v = j_.get<long long>();
    if (v < lo || v > hi) fail("expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return int(v);
  }
  std::string string() const {
    if (!j_.is_string()) fail("expected a string");
    return j_.get<std::string>();
  }
  /// One of a few named values: a string naming one of `options`, else an error listing them
  /// ("expected \"a\", \"b\" or \"c\"").
  template <class T>
  T choice(std::initializer_list<std::pair<const char*, T>> options) const {
    const std::string s = string();
    for (const auto& [name, value] : options)
      if (s == name) return value;
    std::string list;
    size_t k = 0;
    for (const auto& option : options) {
      if (k > 0) list += k + 1 == options.size() ? " or " : ", ";
      list.append(1, '"').append(option.first).append(1, '"');
      ++k;
    }
    fail("expected " + list);
  }
  glm::dvec3 vec3() const {
    if (!j_.is_array() || j_.size() != 3) fail("expected an array of 3 numbers");
    return {at(0).number(), at(1).number(), at(2).number()};
  }
  glm::dvec3 direction() const {
    glm::dvec3 v = vec3();
    if (glm::length(v) == 0) fail("expected a non-zero direction");
    return glm::normalize(v);
  }
  glm::dvec3 color() const {
    glm::dvec3 c = vec3();
    if (c.r < 0 || c.g < 0 || c.b < 0) fail("expected a non-negative colour");
    return c;
  }

 private:
  const nlohmann::json& j_;
  std::string path_;
  const std::string& src_;
};

}  // namespace barcast::detail
