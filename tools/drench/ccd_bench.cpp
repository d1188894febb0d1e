// drench ccd-bench: the project's point-triangle CCD on query files with exact ground truth.
#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "drench/io/ccd_queries.hpp"

namespace drench::cli {

int ccd_bench(const std::vector<std::string>& files) {
  std::vector<CcdQuery> queries;
  for (const auto& f : files) {
    auto q = as_input([&] { return read_ccd_queries(f); });
    queries.insert(queries.end(), q.begin(), q.end());
  }
  long positives = 0, fn = 0, fp = 0;
  std::vector<char> result(queries.size());
  // Repeat the whole set until enough time has passed for a stable per-query figure.
  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  long rounds = 0;
  do {
    for (size_t i = 0; i < queries.size(); ++i) result[i] = point_triangle_ccd(queries[i].motion, 0.0).hit;
    ++rounds;
  } while (clock::now() - start < std::chrono::milliseconds(200) && !queries.empty());
  const double seconds = std::chrono::duration<double>(clock::now() - start).count();
  for (size_t i = 0; i < queries.size(); ++i) {
    positives += queries[i].truth;
    if (queries[i].truth && !result[i]) ++fn;
    if (!queries[i].truth && result[i]) ++fp;
  }
  nlohmann::json j = {{"queries", queries.size()},
                      {"positives", positives},
                      {"false_negatives", fn},
                      {"false_positives", fp},
                      {"ns_per_query", queries.empty() ? 0.0 : 1e9 * seconds / (rounds * queries.size())}};
  std::cout << j.dump() << "\n";
  return fn == 0 ? 0 : 1;
}

}  // namespace drench::cli
