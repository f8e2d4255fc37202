#pragma once
// The JSON reader and writer behind flytrap's "visit every field once" I/O (sim/scenario_json.hpp,
// mission/settings_json.hpp; needs nlohmann-json). A visitor calls io.object(key, fn),
// io.field(key, value) and io.enumeration(key, value, names) for each field; JsonReader reads the
// keys present (absent keys keep the value), rejects unknown keys, wrong types and unknown enum
// names with Status::InvalidInput and a message naming the key; JsonWriter writes every key.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "flytrap/core/status.hpp"

namespace flytrap::detail {

class JsonReader {
 public:
  /// `prefix` starts every key in messages ("mission." gives "mission.guidance.standoff: ...").
  explicit JsonReader(const nlohmann::json& root, std::string prefix = "") { push(&root, std::move(prefix)); }
  Result result() const { return err_; }
  bool failed() const { return !err_.ok(); }

  template <class Fn>
  void object(const char* key, Fn&& fn) {
    if (failed()) return;
    const nlohmann::json* j = find(key);
    if (!j) return;
    if (!j->is_object()) return fail(key, "must be an object");
    push(j, path(key) + ".");
    fn();
    finish();
    stack_.pop_back();
  }
  /// A number, or "inf" / "-inf" (JSON has no infinity; JsonWriter writes them so).
  void field(const char* key, double& v) {
    if (const nlohmann::json* j = take(key)) {
      if (j->is_string() && (*j == "inf" || *j == "-inf")) {
        v = *j == "inf" ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
        return;
      }
      if (!j->is_number()) return fail(key, "must be a number");
      v = j->get<double>();
    }
  }
  void field(const char* key, int& v) {
    if (const nlohmann::json* j = take(key)) {
      if (!j->is_number_integer()) return fail(key, "must be an integer");
      const auto x = j->get<std::int64_t>();
      if (x < -1000000000LL || x > 1000000000LL) return fail(key, "integer out of range");
      v = static_cast<int>(x);
    }
  }
  void field(const char* key, std::uint64_t& v) {
    if (const nlohmann::json* j = take(key)) {
      if (j->is_number_unsigned()) v = j->get<std::uint64_t>();
      else if (j->is_number_integer() && j->get<std::int64_t>() >= 0) v = static_cast<std::uint64_t>(j->get<std::int64_t>());
      else return fail(key, "must be a non-negative integer");
    }
  }
  void field(const char* key, bool& v) {
    if (const nlohmann::json* j = take(key)) {
      if (!j->is_boolean()) return fail(key, "must be true or false");
      v = j->get<bool>();
    }
  }
  template <int N>
  void field(const char* key, Eigen::Matrix<double, N, 1>& v) {
    if (const nlohmann::json* j = take(key)) {
      if (!j->is_array() || j->size() != static_cast<std::size_t>(N))
        return fail(key, N == 2 ? "must be an array of 2 numbers" : "must be an array of 3 numbers");
      for (int i = 0; i < N; ++i) {
        if (!(*j)[i].is_number()) return fail(key, "array elements must be numbers");
        v[i] = (*j)[i].get<double>();
      }
    }
  }
  template <class E>
  void enumeration(const char* key, E& v, std::initializer_list<std::pair<const char*, E>> names) {
    if (const nlohmann::json* j = take(key)) {
      std::string allowed;
      if (j->is_string()) {
        const std::string s = j->get<std::string>();
        for (const auto& [n, e] : names)
          if (s == n) {
            v = e;
            return;
          }
      }
      for (const auto& [n, e] : names) allowed += std::string(allowed.empty() ? "" : " | ") + n;
      return fail(key, ("must be one of " + allowed).c_str());
    }
  }
  void finish() {
    if (failed()) return;
    const Frame& f = stack_.back();
    for (auto it = f.j->begin(); it != f.j->end(); ++it)
      if (!f.used.count(it.key())) {
        err_ = Result::error(Status::InvalidInput, "%s%s: unknown key", f.prefix.c_str(), it.key().c_str());
        return;
      }
  }

 private:
  struct Frame {
    const nlohmann::json* j;
    std::string prefix;
    std::set<std::string> used;
  };
  void push(const nlohmann::json* j, std::string prefix) { stack_.push_back(Frame{j, std::move(prefix), {}}); }
  std::string path(const char* key) const { return stack_.back().prefix + key; }
  const nlohmann::json* find(const char* key) {
    Frame& f = stack_.back();
    f.used.insert(key);
    auto it = f.j->find(key);
    return it == f.j->end() ? nullptr : &*it;
  }
  const nlohmann::json* take(const char* key) { return failed() ? nullptr : find(key); }
  void fail(const char* key, const char* what) {
    if (!failed()) err_ = Result::error(Status::InvalidInput, "%s: %s", path(key).c_str(), what);
  }
  std::vector<Frame> stack_;
  Result err_;
};

class JsonWriter {
 public:
  nlohmann::json root = nlohmann::json::object();
  template <class Fn>
  void object(const char* key, Fn&& fn) {
    nlohmann::json* parent = cur_;
    (*parent)[key] = nlohmann::json::object();
    cur_ = &(*parent)[key];
    fn();
    cur_ = parent;
  }
  template <class T>
  void field(const char* key, const T& v) { (*cur_)[key] = v; }
  void field(const char* key, const double& v) {
    if (std::isinf(v)) (*cur_)[key] = v > 0 ? "inf" : "-inf";
    else (*cur_)[key] = v;
  }
  template <int N>
  void field(const char* key, const Eigen::Matrix<double, N, 1>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (int i = 0; i < N; ++i) a.push_back(v[i]);
    (*cur_)[key] = a;
  }
  template <class E>
  void enumeration(const char* key, const E& v, std::initializer_list<std::pair<const char*, E>> names) {
    for (const auto& [n, e] : names)
      if (e == v) (*cur_)[key] = n;
  }

 private:
  nlohmann::json* cur_ = &root;
};

/// Parses a JSON file (comments allowed); `what` names it in the messages ("scenario file").
inline Result read_json_file(const std::string& path, const char* what, nlohmann::json& out) {
  std::ifstream in(path);
  if (!in) return Result::error(Status::InvalidInput, "%s '%s' cannot be opened", what, path.c_str());
  try {
    out = nlohmann::json::parse(in, nullptr, true, /*ignore_comments=*/true);
  } catch (const nlohmann::json::exception& e) {
    return Result::error(Status::InvalidInput, "%s '%s': %s", what, path.c_str(), e.what());
  }
  return Result::success();
}

/// The one-key form behind the apps' --set KEY=VALUE: `key` is a dotted path ("intercept.lead_time")
/// and `value` JSON text ("0.09", "true", "inf"; a bare word that is not JSON is taken as a
/// string). `out` becomes the nested object {"intercept": {"lead_time": 0.09}}, for a JsonReader.
inline Result dotted_key_object(const std::string& key, const std::string& value, const char* what,
                                nlohmann::json& out) {
  if (key.empty() || key.front() == '.' || key.back() == '.' || key.find("..") != std::string::npos)
    return Result::error(Status::InvalidInput, "%s '%s': not a dotted key", what, key.c_str());
  nlohmann::json v = nlohmann::json::parse(value, nullptr, /*allow_exceptions=*/false);
  if (v.is_discarded()) v = value;
  out = nlohmann::json::object();
  nlohmann::json* node = &out;
  for (std::size_t b = 0;;) {
    const std::size_t e = key.find('.', b);
    node = &(*node)[key.substr(b, e == std::string::npos ? std::string::npos : e - b)];
    if (e == std::string::npos) break;
    b = e + 1;
  }
  *node = std::move(v);
  return Result::success();
}

}  // namespace flytrap::detail
