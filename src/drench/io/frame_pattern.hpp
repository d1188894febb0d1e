#pragma once
// splashsurf-style frame sequences: a file name with `{}` where the frame number goes
// (`frames/water_{}.vtk` matches water_00000.vtk, water_00010.vtk, ...).
#include <filesystem>
#include <string>
#include <vector>

namespace drench {

// True when `pattern` names a sequence (contains `{}`).
bool is_frame_pattern(const std::string& pattern);

struct PatternMatch {
  std::string number;          // the digits that stand for `{}`, as in the file name ("00010")
  std::filesystem::path file;  // the matching file
};

// The existing regular files matching `pattern`: exactly one `{}`, in the file name (not in a folder), stands
// for one or more digits. Sorted by number (ties by name). Throws std::invalid_argument naming the pattern
// when it has no or several `{}` or one in a folder name, std::runtime_error when its folder cannot be
// listed.
std::vector<PatternMatch> match_frame_pattern(const std::string& pattern);

// `pattern` with its `{}` replaced by `number`.
std::filesystem::path fill_frame_pattern(const std::string& pattern, const std::string& number);

// The series file for a pattern's files: `<folder>/<name before {} without a trailing _ -
// .><extension>.series`
// (`surf/water_{}.obj` -> surf/water.obj.series, as FrameSeries names them; `{}.vtk` -> frames.vtk.series).
std::filesystem::path frame_pattern_series(const std::string& pattern);

}  // namespace drench
