#pragma once
// drench study (study.cpp): a scene over a grid of settings against a reference run; speed against error.
#include <string>
#include <vector>

namespace drench::cli {

struct StudyOptions {
  std::string scene;
  std::vector<std::string> vary;       // --vary key=v1,v2,...: the grid is every combination
  std::vector<std::string> reference;  // --reference key=value: the reference run's settings
  std::vector<std::string> sets;       // --set key=value: every run, the reference included
  std::string out;                     // default: the scene's output.dir + "/study"
  int jobs = 1;                        // runs at the same time
  bool quiet = false;
};

// Runs every setting and the reference through `drench run` (child processes, `jobs` at a time; a setting
// whose folder holds a complete summary.json of the same settings is not rerun), measures each against the
// reference, and writes DIR/study.json, study.csv and study.png. Exit codes: 0 done; 2 bad input (nothing
// started); 1 a run failed (the others are still measured and written); 130 interrupted.
int study(const StudyOptions& o);

}  // namespace drench::cli
