#pragma once
// How the scene module reads a JSON object of a scene (scene.cpp and every solver kind, solver_kind.hpp):
// each key it asks for is checked for its type and range, and the keys nobody asked for are refused when
// the Reader goes out of scope. Every refusal is SceneError "FILE: 'key' why" (refuse, scene.hpp).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench::scene {

class Reader {
 public:
  // `path` is the object's key ("participants[0].mesh"; "" for the document itself).
  Reader(const nlohmann::json& j, std::string path, const std::filesystem::path& file);
  ~Reader() noexcept(false);  // refuses the first key nobody asked for
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  bool has(const std::string& k);
  const nlohmann::json& at(const std::string& k);
  std::string key(const std::string& k) const;

  double number(const std::string& k, double fallback, bool positive = false, bool nonnegative = false);
  double required_number(const std::string& k, bool positive);
  // Every integer of a scene is in [min, max] (max at most 10^9, so that counts and products of two stay
  // far from overflowing): checked on the JSON value, before any conversion could wrap it.
  long integer_value(const nlohmann::json& v, const std::string& k, long min, long max = 1'000'000'000) const;
  long integer(const std::string& k, long fallback, long min, long max = 1'000'000'000);
  bool boolean(const std::string& k, bool fallback);
  // A string; one of `allowed` when that is not empty.
  std::string string(const std::string& k, const std::string& fallback,
                     const std::vector<std::string>& allowed = {});
  Vec3 vec3(const std::string& k, const Vec3& fallback, bool required = false);
  [[noreturn]] void fail(const std::string& k, const std::string& why) const;
  const std::filesystem::path& file() const { return file_; }

 private:
  const nlohmann::json& j_;
  std::string path_;
  const std::filesystem::path& file_;
  std::set<std::string> used_;
};

}  // namespace drench::scene
