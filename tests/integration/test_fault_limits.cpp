// Absurd sizes at the adapter API: drench_state(p, 2^31) (C ABI) used to block in the allocation of the
// window's buffers; it returns an error at once over both transports, and the shm link itself refuses such
// a state(n). The session then ends (the coupler exits non-zero naming the participant), no segment stays.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>

#include "child_process.hpp"
#include "drench/drench.h"
#include "drench/transport/link.hpp"
#include "session.hpp"

namespace drench::test {
namespace {

constexpr uint64_t kHuge = uint64_t{1} << 31;

class FaultLimits : public ::testing::TestWithParam<std::string> {};

TEST_P(FaultLimits, drench_state_of_2_to_the_31_points_returns_an_error_instead_of_blocking) {
  Watchdog dog(60s, "drench_state 2^31");
  Session s(GetParam(), "state31");
  setenv("CYCLONEDDS_URI", "file://" DRENCH_DDS_LOOPBACK_CONFIG, 1);
  auto daemon = s.daemon(s.scene({{"water", "sph", "fluid", {}}}, 50));
  drench_participant* p = drench_connect("water", s.uri().c_str());
  ASSERT_NE(p, nullptr) << drench_last_error();
  const std::vector<double> w(10, 1.0);
  ASSERT_EQ(drench_declare(p, DRENCH_FLUID, 10, w.data(), nullptr, 0), DRENCH_OK) << drench_last_error();
  drench_window win{};
  ASSERT_EQ(drench_next_window(p, &win), DRENCH_OK) << drench_last_error();
  double *x0 = nullptr, *x1 = nullptr, *inv = nullptr;
  ASSERT_EQ(drench_state(p, 10, &x0, &x1, &inv), DRENCH_OK) << drench_last_error();  // the same call works
  const auto t = std::chrono::steady_clock::now();
  EXPECT_EQ(drench_state(p, kHuge, &x0, &x1, &inv), DRENCH_ERROR);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  std::printf("drench_state(p, 2^31) over %s: error after %.6f s: %s\n", GetParam().c_str(), took,
              drench_last_error());
  EXPECT_NE(
      std::string(drench_last_error()).find("state(2147483648): more points than one participant may publish"),
      std::string::npos)
      << drench_last_error();
  drench_finalize(p);
  const auto rc = daemon->wait_for(10s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  EXPECT_NE(*rc, 0) << daemon->log();
  EXPECT_NE(daemon->log().find("'water'"), std::string::npos) << daemon->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// Below the C ABI: the shm link's state() refuses it too (the C++ API calls it directly).
TEST(FaultLimitsShm, the_shm_link_refuses_a_state_of_2_to_the_31_points_naming_the_limit) {
  Watchdog dog(60s, "shm state 2^31");
  Session s("shm", "linkstate31");
  auto daemon = s.daemon(s.scene({{"water", "sph", "fluid", {}}}, 50));
  auto link = transport::make_participant_link(s.uri(), {});
  transport::Declaration d;
  d.name = "water";
  d.role = transport::Role::fluid;
  d.points = 10;
  link->join(d);
  ASSERT_TRUE(link->next_window().has_value());
  EXPECT_EQ(link->state(10).inv_mass.size(), 10u);
  try {
    link->state(kHuge);
    ADD_FAILURE() << "state(2^31) returned";
  } catch (const transport::TransportError& e) {
    EXPECT_EQ(e.kind, transport::TransportError::Kind::bad_input) << e.what();
    EXPECT_NE(
        std::string(e.what()).find("participant 'water': state(2147483648): more points than one participant "
                                   "may publish (268435456)"),
        std::string::npos)
        << e.what();
  }
  link.reset();
  const auto rc = daemon->wait_for(10s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  EXPECT_NE(*rc, 0) << daemon->log();
  EXPECT_NE(daemon->log().find("state(2147483648)"), std::string::npos) << daemon->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

INSTANTIATE_TEST_SUITE_P(Transports, FaultLimits, ::testing::Values("shm", "dds"));

}  // namespace
}  // namespace drench::test
