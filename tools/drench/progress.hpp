#pragma once
// What the commands that watch child processes (drench run, drench study) share for their progress lines.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace drench::cli {

// A JSON file a child process writes (progress, summaries): read whole, or null while it is absent or not yet
// complete, so that watching a run never throws.
inline nlohmann::json read_json(const std::filesystem::path& f) {
  std::ifstream in(f);
  if (!in) return nullptr;
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  return j.is_discarded() ? nlohmann::json() : j;
}

// "12.3 s" below a minute, "4m05s" above, "?" when not finite (an ETA without a rate).
inline std::string format_seconds(double s) {
  char buf[32];
  if (!std::isfinite(s)) return "?";
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  return buf;
}

}  // namespace drench::cli
