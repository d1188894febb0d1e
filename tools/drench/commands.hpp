#pragma once
#include <string>
#include <vector>

namespace drench::cli {

int ccd_bench(const std::vector<std::string>& files);

}  // namespace drench::cli
