#include "drench/io/frame_pattern.hpp"

#include <algorithm>
#include <cctype>
#include <stdexcept>
#include <system_error>

namespace drench {
namespace {

namespace fs = std::filesystem;

// The file name of `pattern` split at its one `{}`.
struct Split {
  fs::path dir;
  std::string prefix, suffix;
};

Split split(const std::string& pattern) {
  const fs::path p(pattern);
  const std::string name = p.filename().string();
  const auto at = name.find("{}");
  if (at == std::string::npos || name.find("{}", at + 2) != std::string::npos ||
      p.parent_path().string().find("{}") != std::string::npos)
    throw std::invalid_argument("frame pattern '" + pattern +
                                "': needs exactly one '{}', in the file name (e.g. frames/water_{}.vtk)");
  return {p.parent_path(), name.substr(0, at), name.substr(at + 2)};
}

}  // namespace

bool is_frame_pattern(const std::string& pattern) {
  return pattern.find("{}") != std::string::npos;
}

std::vector<PatternMatch> match_frame_pattern(const std::string& pattern) {
  const Split s = split(pattern);
  const fs::path dir = s.dir.empty() ? fs::path(".") : s.dir;
  std::vector<PatternMatch> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= s.prefix.size() + s.suffix.size() || name.compare(0, s.prefix.size(), s.prefix) != 0 ||
        name.compare(name.size() - s.suffix.size(), s.suffix.size(), s.suffix) != 0)
      continue;
    const std::string number = name.substr(s.prefix.size(), name.size() - s.prefix.size() - s.suffix.size());
    if (!std::all_of(number.begin(), number.end(),
                     [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
      continue;
    std::error_code regular;
    if (it->is_regular_file(regular)) out.push_back({number, s.dir / name});
  }
  if (ec)
    throw std::runtime_error(dir.string() + ": cannot list the folder of '" + pattern + "': " + ec.message());
  // By value: strip leading zeros, then shorter is smaller.
  auto key = [](const std::string& n) {
    const auto nz = n.find_first_not_of('0');
    return nz == std::string::npos ? std::string() : n.substr(nz);
  };
  std::sort(out.begin(), out.end(), [&](const PatternMatch& a, const PatternMatch& b) {
    const std::string ka = key(a.number), kb = key(b.number);
    if (ka.size() != kb.size()) return ka.size() < kb.size();
    if (ka != kb) return ka < kb;
    return a.file < b.file;
  });
  return out;
}

fs::path fill_frame_pattern(const std::string& pattern, const std::string& number) {
  const Split s = split(pattern);
  return s.dir / (s.prefix + number + s.suffix);
}

fs::path frame_pattern_series(const std::string& pattern) {
  const Split s = split(pattern);
  std::string stem = s.prefix;
  while (!stem.empty() && (stem.back() == '_' || stem.back() == '-' || stem.back() == '.')) stem.pop_back();
  if (stem.empty()) stem = "frames";
  return s.dir / (stem + s.suffix + ".series");
}

}  // namespace drench
