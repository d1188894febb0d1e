// Squatting and session runs over shm: a segment of another user (or one that others may write) under a
// session's name is refused by drench-coupler and by a participant, exit 2 naming the segment and its
// owner, and never mapped; a participant resumed after its session died never removes the segments of a
// later session run on the same name, and a third coupler on that live name is refused.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>

#include "child_process.hpp"
#include "session.hpp"

namespace drench::test {
namespace {

constexpr uid_t kNobody = 65534;
const std::string kMarker = "a squatter's bytes";

// Creates /dev/shm/NAME holding kMarker, owned by `owner` with `mode`; false when that is not permitted.
bool squat(const std::string& name, uid_t owner, mode_t mode) {
  const int fd = shm_open(("/" + name).c_str(), O_RDWR | O_CREAT | O_EXCL, 0600);
  if (fd < 0) return false;
  const bool ok = ftruncate(fd, 65536) == 0 &&
                  write(fd, kMarker.data(), kMarker.size()) == ssize_t(kMarker.size()) &&
                  fchown(fd, owner, static_cast<gid_t>(-1)) == 0 && fchmod(fd, mode) == 0;
  close(fd);
  return ok;
}

// What the segment holds at its start: kMarker while nobody attached to it and wrote a header.
std::string head_of(const std::string& name) {
  std::ifstream in("/dev/shm/" + name, std::ios::binary);
  std::string s(kMarker.size(), '\0');
  in.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}

// Both ends refuse `segment` (in session s), exit 2, naming it and `why`; it stays as the squatter made it;
// once it is gone the same session runs (the refusal was the segment's, nothing else).
void expect_refused(Session& s, const std::string& segment, const std::string& why) {
  const std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "50"}}};
  const fs::path scene = s.scene(peers, 5);
  auto daemon = s.daemon(scene);
  const auto rc = daemon->wait_for(10s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  EXPECT_EQ(*rc, 2) << daemon->log();
  EXPECT_NE(daemon->log().find("segment /dev/shm/" + segment), std::string::npos) << daemon->log();
  EXPECT_NE(daemon->log().find(why), std::string::npos) << daemon->log();
  if (segment == "drench." + s.session()) {  // a participant looks for the control segment only
    auto water = s.participant(peers[0]);
    const auto prc = water->wait_for(10s);
    ASSERT_TRUE(prc.has_value()) << water->log();
    EXPECT_EQ(*prc, 2) << water->log();
    EXPECT_NE(water->log().find("segment /dev/shm/" + segment), std::string::npos) << water->log();
    EXPECT_NE(water->log().find(why), std::string::npos) << water->log();
  }
  EXPECT_EQ(head_of(segment), kMarker) << "a process attached to the squatted segment and wrote to it";
  ASSERT_EQ(shm_unlink(("/" + segment).c_str()), 0);
  auto again = s.daemon(scene);
  auto water = s.participant(peers[0], "water_again");
  EXPECT_EQ(again->wait_for(20s), 0) << again->log();
  EXPECT_EQ(water->wait_for(5s), 0) << water->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST(FaultShmOwner, a_control_segment_of_another_user_is_refused_by_coupler_and_participant) {
  Watchdog dog(60s, "squatted control segment");
  Session s("shm", "squat");
  const std::string seg = "drench." + s.session();
  if (!squat(seg, kNobody, 0600)) {
    shm_unlink(("/" + seg).c_str());
    GTEST_SKIP() << "cannot give a segment to uid 65534 (not root)";
  }
  expect_refused(s, seg, "belongs to uid 65534");
}

TEST(FaultShmOwner, a_data_segment_of_another_user_in_the_session_is_refused_by_the_coupler) {
  Watchdog dog(60s, "squatted data segment");
  Session s("shm", "squatdata");
  const std::string seg = "drench." + s.session() + ".s0.g0";
  if (!squat(seg, kNobody, 0600)) {
    shm_unlink(("/" + seg).c_str());
    GTEST_SKIP() << "cannot give a segment to uid 65534 (not root)";
  }
  expect_refused(s, seg, "belongs to uid 65534");
}

// Our own user's segment, but writable by everyone: not one drench made (drench creates 0600).
TEST(FaultShmOwner, a_control_segment_writable_by_others_is_refused) {
  Watchdog dog(60s, "world-writable control segment");
  Session s("shm", "squatmode");
  const std::string seg = "drench." + s.session();
  ASSERT_TRUE(squat(seg, geteuid(), 0666));
  expect_refused(s, seg, "has mode 0666, writable by group or others");
}

// Session run A: water (slot 0) and plate; water stopped, A's coupler killed, plate leaves. Session run B
// on the same name: its coupler and its own water (slot 0 again, the same data segment name) join. The old
// water resumes, finds its coupler dead and leaves: it used to remove its data segment by name (B's now)
// and, its daemon being dead, every segment of the name (B's control segment too), so B failed and a
// third coupler was accepted on B's live name.
TEST(FaultShmOwner, a_resumed_participant_of_an_old_session_run_leaves_a_live_session_alone) {
  Watchdog dog(90s, "resumed participant");
  Session s("shm", "resumed");
  const std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "50"}},
                                   {"plate", "mesh", "kinematic", {}}};
  auto daemon_a = s.daemon(s.scene(peers, 3000));
  auto old_water = s.participant(peers[0], "water_a");
  std::this_thread::sleep_for(300ms);  // water takes slot 0
  auto plate_a = s.participant(peers[1], "plate_a");
  ASSERT_TRUE(old_water->wait_for_log("window 5\n", 20s)) << old_water->log();
  old_water->signal(SIGSTOP);
  wait_until_stopped(old_water->pid());
  daemon_a->signal(SIGKILL);
  daemon_a->wait_for(2s);
  ASSERT_EQ(plate_a->wait_for(3s), 3) << plate_a->log();

  const fs::path scene_b = s.scene(peers, 20);
  auto daemon_b = s.daemon(scene_b);
  auto water_b = s.participant(peers[0], "water_b");
  const std::string data0 = "drench." + s.session() + ".s0.g0";
  for (int i = 0; i < 500 && !fs::exists("/dev/shm/" + data0); ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(fs::exists("/dev/shm/" + data0)) << water_b->log();
  std::this_thread::sleep_for(100ms);  // B accepted its water; it waits for a plate

  old_water->signal(SIGCONT);
  const auto rc = old_water->wait_for(5s);
  ASSERT_TRUE(rc.has_value()) << old_water->log();
  EXPECT_EQ(*rc, 3) << old_water->log();
  EXPECT_NE(old_water->log().find("drench-coupler"), std::string::npos) << old_water->log();
  const auto left = leftover_segments(s.session());
  EXPECT_NE(std::find(left.begin(), left.end(), "drench." + s.session()), left.end())
      << "B's control segment is gone";
  EXPECT_NE(std::find(left.begin(), left.end(), data0), left.end()) << "B's water's data segment is gone";

  Child third({kBin + "/drench-coupler", scene_b.string(), "--uri", s.uri()}, s.dir() / "third.log");
  EXPECT_EQ(third.wait_for(10s), 3) << third.log();
  EXPECT_NE(third.log().find("is in use by drench-coupler"), std::string::npos) << third.log();

  auto plate_b = s.participant(peers[1], "plate_b");
  EXPECT_EQ(daemon_b->wait_for(20s), 0) << daemon_b->log();
  EXPECT_EQ(s.summary()["windows"], 20);
  EXPECT_EQ(water_b->wait_for(5s), 0) << water_b->log();
  EXPECT_EQ(plate_b->wait_for(5s), 0) << plate_b->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

}  // namespace
}  // namespace drench::test
