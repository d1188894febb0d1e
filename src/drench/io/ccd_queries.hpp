#pragma once
#include <string>
#include <vector>

#include "drench/geometry/point_triangle_ccd.hpp"

namespace drench {

struct CcdQuery {
  PointTriangleMotion motion;
  bool truth = false;  // exact answer: the point touches the triangle at some t in [0, 1]
};

// Reads a query file of the CCD benchmark format: 8 rows per query (v_t0, f0_t0, f1_t0, f2_t0, v_t1,
// f0_t1, f1_t1, f2_t1), each "x_num,x_den,y_num,y_den,z_num,z_den,truth" with exact rationals.
// Throws std::runtime_error naming the file and line on malformed input or a coordinate that does not
// convert to a double exactly.
std::vector<CcdQuery> read_ccd_queries(const std::string& path);

}  // namespace drench
