#include "drench/io/ccd_queries.hpp"

#include <boost/multiprecision/cpp_int.hpp>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace drench {
namespace {

using boost::multiprecision::cpp_int;
using boost::multiprecision::cpp_rational;

double exact_double(const std::string& num, const std::string& den, const std::string& where) {
  cpp_rational q;
  try {
    q = cpp_rational(cpp_int(num), cpp_int(den));
  } catch (const std::exception&) {
    throw std::runtime_error(where + ": not a rational number: " + num + "/" + den);
  }
  const double d = q.convert_to<double>();
  if (cpp_rational(d) != q) throw std::runtime_error(where + ": " + num + "/" + den + " is not a double");
  return d;
}

}  // namespace

std::vector<CcdQuery> read_ccd_queries(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<CcdQuery> out;
  std::string line;
  int lineno = 0;
  Vec3 rows[8];
  int truth[8];
  int row = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) f.push_back(cell);
    const std::string where = path + ":" + std::to_string(lineno);
    if (f.size() != 7)
      throw std::runtime_error(where + ": expected 7 fields, got " + std::to_string(f.size()));
    for (int c = 0; c < 3; ++c) rows[row][c] = exact_double(f[2 * c], f[2 * c + 1], where);
    if (f[6] != "0" && f[6] != "1") throw std::runtime_error(where + ": truth must be 0 or 1");
    truth[row] = f[6] == "1";
    if (++row == 8) {
      CcdQuery q;
      q.motion = {rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7]};
      q.truth = truth[0];
      for (int r = 1; r < 8; ++r)
        if (truth[r] != truth[0]) throw std::runtime_error(where + ": truth differs within one query");
      out.push_back(q);
      row = 0;
    }
  }
  if (row != 0) throw std::runtime_error(path + ": ends inside a query (rows not a multiple of 8)");
  return out;
}

}  // namespace drench
