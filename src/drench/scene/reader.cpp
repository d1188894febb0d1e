#include "drench/scene/reader.hpp"

#include <cmath>
#include <exception>

#include "drench/scene/scene.hpp"

namespace drench::scene {

using nlohmann::json;

Reader::Reader(const json& j, std::string path, const std::filesystem::path& file)
    : j_(j), path_(std::move(path)), file_(file) {
  if (j_.is_object()) return;
  if (path_.empty())  // the document itself: there is no key to name ('' named nothing)
    throw SceneError(file_.string() + ": the scene (the file's top level) must be a JSON object, not " +
                     j_.type_name());
  fail(path_, "must be an object");
}

Reader::~Reader() noexcept(false) {
  if (std::uncaught_exceptions()) return;
  for (const auto& [k, v] : j_.items())
    if (!used_.count(k)) fail(key(k), "is not a known key here");
}

bool Reader::has(const std::string& k) {
  used_.insert(k);
  return j_.contains(k);
}

const json& Reader::at(const std::string& k) {
  used_.insert(k);
  return j_.at(k);
}

std::string Reader::key(const std::string& k) const {
  return path_.empty() ? k : path_ + "." + k;
}

double Reader::number(const std::string& k, double fallback, bool positive, bool nonnegative) {
  if (!has(k)) return fallback;
  const json& v = at(k);
  if (!v.is_number()) fail(key(k), "must be a number, not " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(key(k), "must be finite");
  if (positive && !(x > 0)) fail(key(k), "must be positive, not " + v.dump());
  if (nonnegative && x < 0) fail(key(k), "must not be negative, not " + v.dump());
  return x;
}

double Reader::required_number(const std::string& k, bool positive) {
  if (!has(k)) fail(key(k), "is required");
  return number(k, 0, positive);
}

long Reader::integer_value(const json& v, const std::string& k, long min, long max) const {
  const auto range = "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "], not ";
  if (!v.is_number_integer()) fail(k, "must be " + range + v.dump());
  const bool huge = v.is_number_unsigned() && v.get<unsigned long>() > static_cast<unsigned long>(max);
  if (huge || v.get<long>() < min || v.get<long>() > max) fail(k, "must be " + range + v.dump());
  return v.get<long>();
}

long Reader::integer(const std::string& k, long fallback, long min, long max) {
  return has(k) ? integer_value(at(k), key(k), min, max) : fallback;
}

bool Reader::boolean(const std::string& k, bool fallback) {
  if (!has(k)) return fallback;
  const json& v = at(k);
  if (!v.is_boolean()) fail(key(k), "must be true or false, not " + v.dump());
  return v.get<bool>();
}

std::string Reader::string(const std::string& k, const std::string& fallback,
                           const std::vector<std::string>& allowed) {
  if (!has(k)) return fallback;
  const json& v = at(k);
  if (!v.is_string()) fail(key(k), "must be a string, not " + v.dump());
  const std::string s = v.get<std::string>();
  if (allowed.empty()) return s;
  std::string list;
  for (const std::string& a : allowed) {
    if (s == a) return s;
    list += (list.empty() ? "" : " | ") + a;
  }
  fail(key(k), "is '" + s + "', expected " + list);
}

Vec3 Reader::vec3(const std::string& k, const Vec3& fallback, bool required) {
  if (!has(k)) {
    if (required) fail(key(k), "is required");
    return fallback;
  }
  const json& v = at(k);
  if (!v.is_array() || v.size() != 3) fail(key(k), "must be an array of 3 numbers, not " + v.dump());
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) fail(key(k), "must be an array of 3 numbers, not " + v.dump());
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) fail(key(k), "must be finite");
  }
  return out;
}

void Reader::fail(const std::string& k, const std::string& why) const {
  refuse(file_, k, why);
}

}  // namespace drench::scene
