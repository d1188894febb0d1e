// shm://SESSION: the session over POSIX shared memory (Boost.Interprocess).
//
// Segments (all 0600, under /dev/shm):
//   drench.SESSION             control block, created by the daemon: header, window announcements,
//                              the daemon's heartbeat and one slot per participant
//   drench.SESSION.sN.gG       participant slot N's data (generation G): x0, x1, w, triangles written by
//                              the participant, corrections written by the daemon; a fluid's (no
//                              triangles) also the boundary samples written by the daemon with its
//                              corrections and its reactions written with its state (kMaxBoundarySamples
//                              each; pages never written take no memory)
// Every field that two processes touch is a lock-free atomic (static_asserts below) with one writer; no
// mutex exists, so a process that dies can never leave a lock held. Waits spin briefly, then sleep on a
// futex in the shared page with a short timeout, checking the peer's pid and heartbeat between sleeps.
#include <dirent.h>
#include <linux/futex.h>
#include <pwd.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <boost/interprocess/mapped_region.hpp>
#include <boost/interprocess/shared_memory_object.hpp>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include "drench/transport/link.hpp"

namespace drench::transport {
namespace {

namespace bip = boost::interprocess;

constexpr uint64_t kControlMagic = 0x31434e4552443a43ull;  // "C:DRENC1"
constexpr uint64_t kDataMagic = 0x31444e4552443a44ull;     // "D:DREND1"
constexpr int kMaxSlots = static_cast<int>(kMaxParticipants);
constexpr auto kBeatInterval = std::chrono::milliseconds(100);
constexpr auto kSpin = std::chrono::microseconds(50);
constexpr auto kCheckEvery = std::chrono::milliseconds(5);
const char* const kDaemon = "drench-coupler";

static_assert(std::atomic<uint32_t>::is_always_lock_free);
static_assert(std::atomic<uint64_t>::is_always_lock_free);
static_assert(std::atomic<int64_t>::is_always_lock_free);
static_assert(sizeof(std::atomic<uint32_t>) == 4, "futex words must be plain 32-bit integers");

enum SlotState : uint32_t { kFree = 0, kClaimed, kDeclared, kAccepted, kRefused, kLeft };
enum SessionState : uint32_t { kJoining = 0, kRunning, kFinished, kAborted };

int64_t now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);  // one clock for every process on the host
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Slot {
  std::atomic<uint32_t> state;
  std::atomic<uint32_t> bell;  // the daemon rings the participant
  std::atomic<int32_t> pid;
  std::atomic<int64_t> beat_ns;
  std::atomic<uint64_t> generation;  // of the data segment
  std::atomic<uint64_t> published;   // states published since joining (one per window and repeat)
  std::atomic<uint64_t> corrected;   // the `published` count whose corrections are in the data segment
  char name[kMaxNameLength + 1];
  char message[256];  // the daemon's refusal, or the participant's reason for leaving
};

struct Control {
  uint64_t magic;
  uint32_t version;
  uint32_t slots;
  std::atomic<int32_t> daemon_pid;
  std::atomic<int64_t> daemon_beat_ns;
  std::atomic<uint32_t> session_state;
  std::atomic<uint32_t> daemon_bell;  // participants ring the daemon
  std::atomic<uint32_t> window_bell;  // the daemon rings every participant
  std::atomic<uint64_t> window_seq;   // index + 1 of the announced window
  double t, dt;                       // of the announced window (written before window_seq)
  uint64_t windows;                   // Welcome
  double t0, dt0;
  char message[256];  // why the session was aborted
  Slot slot[kMaxSlots];
  uint64_t nonce;  // this session run's random id: a participant of an older run never removes its segments
};

struct DataHeader {
  uint64_t magic;
  uint32_t protocol_version;
  uint32_t role;
  uint64_t capacity;  // points the arrays hold
  uint64_t declared_points;
  uint64_t triangles;
  uint64_t count;   // points in the published window
  uint64_t window;  // index of the published window
  uint64_t corrections;
  uint64_t flags;   // bit 0: the participant repeats windows (Declaration::repeats)
  uint64_t repeat;  // with the corrections: the repeat the daemon asks for (0: none)
  uint64_t bytes;   // size of the whole segment
  uint32_t library_version;  // Declaration::library_version
  uint32_t unused;
  uint64_t boundary;   // with the corrections: boundary samples the daemon wrote (fluids only)
  uint64_t reactions;  // with the state: boundary samples the participant wrote reactions for (fluids only)
};

struct DataLayout {
  uint64_t x0, x1, w, tri, corr, bnd, react, bytes;
};
// Where a data segment's arrays lie for `capacity` points and `triangles` triangles; nullopt when the
// sizes do not fit in 64 bits. Header values are untrusted: 24 * (capacity + 2^61) wraps to 24 * capacity.
std::optional<DataLayout> data_layout(uint64_t capacity, uint64_t triangles) {
  bool wraps = false;
  auto after = [&](uint64_t start, uint64_t n, uint64_t size) {
    uint64_t bytes = 0, end = 0;
    wraps |= __builtin_mul_overflow(n, size, &bytes) || __builtin_add_overflow(start, bytes, &end);
    return end;
  };
  DataLayout l{};
  l.x0 = sizeof(DataHeader);
  l.x1 = after(l.x0, capacity, 24);
  l.w = after(l.x1, capacity, 24);
  l.tri = after(l.w, capacity, 8);
  l.corr = after(after(l.tri, triangles, 12), 1, 31) / 32 * 32;
  const uint64_t records =
      after(3 * kMaxEmitsPerWindow, capacity, kMaxCorrectionsPerPoint);  // max_corrections()
  l.bnd = after(l.corr, records, sizeof(WireCorrection));
  const uint64_t samples = triangles == 0 ? kMaxBoundarySamples : 0;  // a fluid's segment only
  l.react = after(l.bnd, samples, 8 * kBoundaryValues);
  l.bytes = after(l.react, samples, 24);
  if (wraps) return std::nullopt;
  return l;
}

std::string control_name(const std::string& session) { return "drench." + session; }
std::string data_name(const std::string& session, int slot, uint64_t gen) {
  return "drench." + session + ".s" + std::to_string(slot) + ".g" + std::to_string(gen);
}

void futex_wait(std::atomic<uint32_t>& word, uint32_t expected, std::chrono::microseconds timeout) {
  timespec ts{static_cast<time_t>(timeout.count() / 1'000'000), static_cast<long>(timeout.count() % 1'000'000) * 1000};
  syscall(SYS_futex, reinterpret_cast<uint32_t*>(&word), FUTEX_WAIT, expected, &ts, nullptr, 0);
}
void ring(std::atomic<uint32_t>& word) {
  word.fetch_add(1, std::memory_order_release);
  syscall(SYS_futex, reinterpret_cast<uint32_t*>(&word), FUTEX_WAKE, INT32_MAX, nullptr, nullptr, 0);
}

// True when `pid` no longer runs: gone, or a zombie its parent has not reaped yet.
bool process_gone(int32_t pid) {
  if (pid <= 0) return false;
  if (kill(pid, 0) == -1) return errno == ESRCH;
  char path[64];
  std::snprintf(path, sizeof path, "/proc/%d/stat", pid);
  FILE* f = std::fopen(path, "r");
  if (!f) return true;
  char state = 0;
  const int got = std::fscanf(f, "%*d (%*[^)]) %c", &state);
  std::fclose(f);
  return got == 1 && (state == 'Z' || state == 'X');
}

// Why a peer counts as dead ("" while it lives): its process is gone, or its heartbeat stopped.
std::string peer_failure(const std::atomic<int32_t>& pid, const std::atomic<int64_t>& beat,
                         std::chrono::milliseconds limit) {
  const int32_t p = pid.load(std::memory_order_acquire);
  if (process_gone(p)) return "(pid " + std::to_string(p) + ") died";
  const int64_t age = now_ns() - beat.load(std::memory_order_acquire);
  if (age > std::chrono::nanoseconds(limit).count())
    return "(pid " + std::to_string(p) + ") stopped answering: no heartbeat for " + std::to_string(age / 1'000'000) +
           " ms";
  return {};
}
bool peer_dead(const std::atomic<int32_t>& pid, const std::atomic<int64_t>& beat, std::chrono::milliseconds limit) {
  return !peer_failure(pid, beat, limit).empty();
}

// Waits until done() holds. Between sleeps on `bell`, check() may throw (a dead peer, an aborted
// session, a corrupted segment); past `limit` a timeout names `peer`. check() runs at least every
// kCheckEvery across calls (`last_check`), also when done() holds at once: counters that a third process
// filled with garbage always look done, and only check() can tell.
template <class Done, class Check>
void wait_until(std::atomic<uint32_t>& bell, Done done, Check check, std::chrono::milliseconds limit,
                const std::string& peer, const std::string& what, const volatile std::sig_atomic_t* cancel,
                Clock::time_point& last_check) {
  auto check_all = [&](Clock::time_point now) {
    check();
    last_check = now;
    if (cancel && *cancel)
      throw TransportError(TransportError::Kind::aborted, {},
                           "interrupted while waiting for " + peer + " (" + what + ")");
  };
  auto checked_done = [&] {
    if (!done()) return false;
    if (const auto now = Clock::now(); now - last_check >= kCheckEvery) check_all(now);
    return true;
  };
  // Spin for a few tens of microseconds first: an answer that comes that fast is not worth a sleep and a
  // wake-up (each costs the scheduler's latency), one that takes longer is.
  // Yielding while spinning lets a peer that shares this core (2 cores, several processes) run at once.
  const auto start = Clock::now();
  for (int spin = 0;; ++spin) {
    if (checked_done()) return;
    if (spin < 256) {
      __builtin_ia32_pause();
    } else {
      sched_yield();
      if (Clock::now() - start > kSpin) break;
    }
  }
  // The peer checks read /proc (tens of microseconds): every few milliseconds, not on every wake-up.
  auto next_check = start + kCheckEvery;
  for (;;) {
    const uint32_t seen = bell.load(std::memory_order_acquire);
    if (checked_done()) return;
    const auto now = Clock::now();
    if (now >= next_check) {
      check_all(now);
      if (now - start > limit)
        throw TransportError(TransportError::Kind::timeout, peer,
                             (peer == kDaemon ? peer : "participant '" + peer + "'") + " did not answer within " +
                                 std::to_string(limit.count()) + " ms (" + what + ")");
      next_check = now + kCheckEvery;
    }
    futex_wait(bell, seen, std::chrono::duration_cast<std::chrono::microseconds>(kCheckEvery));
  }
}

void copy_name(char* dst, size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::memcpy(dst, s.data(), std::min(s.size(), n - 1));
}
std::string read_name(const char* src, size_t n) { return std::string(src, strnlen(src, n)); }

// "uid 65534 (nobody)".
std::string user_name(uid_t uid) {
  std::string out = "uid " + std::to_string(uid);
  passwd pw{}, *found = nullptr;
  char buf[1024];
  if (getpwuid_r(uid, &pw, buf, sizeof buf, &found) == 0 && found) out += std::string(" (") + pw.pw_name + ")";
  return out;
}

// Why segment `name` (its fstat `st`) must not be used ("" when it may): another user owns it, or group or
// others may write it. Anyone can create /dev/shm/drench.NAME first; such a segment is never mapped.
std::string squatted(const std::string& name, const struct stat& st) {
  const std::string seg = "segment /dev/shm/" + name;
  if (st.st_uid != geteuid())
    return seg + " belongs to " + user_name(st.st_uid) + ", not to " + user_name(geteuid()) +
           " who runs this process: refused (remove it, or use another session name)";
  if (st.st_mode & 022) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return seg + " has mode " + mode + ", writable by group or others (drench creates 0600): refused";
  }
  return {};
}
[[noreturn]] void refuse_squatted(const std::string& why) {
  throw TransportError(TransportError::Kind::bad_input, {}, "shm: " + why);
}

// Throws when any segment of the session belongs to another user or is writable by others.
void check_session_owned(const std::string& session) {
  const std::string control = control_name(session), prefix = control + ".";
  DIR* dir = opendir("/dev/shm");
  if (!dir) return;
  std::string why;
  while (dirent* e = readdir(dir)) {
    const std::string name = e->d_name;
    struct stat st {};
    if ((name == control || name.rfind(prefix, 0) == 0) && fstatat(dirfd(dir), e->d_name, &st, AT_SYMLINK_NOFOLLOW) == 0)
      why = squatted(name, st);
    if (!why.empty()) break;
  }
  closedir(dir);
  if (!why.empty()) refuse_squatted(why);
}

// Removes the session's control segment and every data segment of it.
void remove_session_segments(const std::string& session) {
  bip::shared_memory_object::remove(control_name(session).c_str());
  const std::string prefix = control_name(session) + ".";
  if (DIR* dir = opendir("/dev/shm")) {
    while (dirent* e = readdir(dir)) {
      const std::string name = e->d_name;
      if (name.rfind(prefix, 0) == 0) bip::shared_memory_object::remove(name.c_str());
    }
    closedir(dir);
  }
}

// A third process that truncates a mapped segment turns every access past the new end into SIGBUS. The
// handler below puts private zero pages in place of a registered mapping (as Wayland compositors do for
// client buffers) and marks it, so the access goes on and the segment's next check() reports the fault.
struct MappedRange {
  std::atomic<uintptr_t> base{0};
  std::atomic<size_t> size{0};
  std::atomic<bool> faulted{false};
};
constexpr int kMaxRanges = 128;
MappedRange g_ranges[kMaxRanges];
struct sigaction g_previous_sigbus;

extern "C" void on_sigbus(int sig, siginfo_t* info, void* context) {
  const auto a = reinterpret_cast<uintptr_t>(info->si_addr);
  for (MappedRange& r : g_ranges) {
    const uintptr_t base = r.base.load();
    const size_t size = r.size.load();
    if (base == 0 || a < base || a - base >= size) continue;
    mmap(reinterpret_cast<void*>(base), size, PROT_READ | PROT_WRITE, MAP_FIXED | MAP_PRIVATE | MAP_ANONYMOUS,
         -1, 0);
    r.faulted.store(true);
    return;
  }
  // Not ours: what the process had before decides (by default the fault repeats and kills it).
  if (g_previous_sigbus.sa_flags & SA_SIGINFO) return g_previous_sigbus.sa_sigaction(sig, info, context);
  sigaction(SIGBUS, &g_previous_sigbus, nullptr);
}

// Registers a mapping with the SIGBUS handler for as long as it lives (movable, like the mapping).
class BusGuard {
 public:
  BusGuard() = default;
  BusGuard(void* base, size_t size) {
    static std::once_flag installed;
    std::call_once(installed, [] {
      struct sigaction sa {};
      sa.sa_sigaction = on_sigbus;
      sa.sa_flags = SA_SIGINFO;
      sigemptyset(&sa.sa_mask);
      sigaction(SIGBUS, &sa, &g_previous_sigbus);
    });
    for (int i = 0; i < kMaxRanges && i_ < 0; ++i) {
      uintptr_t free = 0;
      if (g_ranges[i].base.compare_exchange_strong(free, reinterpret_cast<uintptr_t>(base))) {
        g_ranges[i].faulted.store(false);
        g_ranges[i].size.store(size);
        i_ = i;
      }
    }
    if (i_ < 0) throw TransportError(TransportError::Kind::system, {}, "shm: more than 128 segments mapped");
  }
  BusGuard(BusGuard&& o) noexcept : i_(std::exchange(o.i_, -1)) {}
  BusGuard& operator=(BusGuard&& o) noexcept {
    release();
    i_ = std::exchange(o.i_, -1);
    return *this;
  }
  ~BusGuard() { release(); }
  bool faulted() const { return i_ >= 0 && g_ranges[i_].faulted.load(); }

 private:
  void release() {
    if (i_ < 0) return;
    g_ranges[i_].size.store(0);
    g_ranges[i_].base.store(0);
    i_ = -1;
  }
  int i_ = -1;
};

// A mapped segment, created or opened. The file stays open so that check() can fstat it: a segment is
// used only up to what it holds now, never up to what it held when mapped.
struct Segment {
  std::string name;
  bip::shared_memory_object shm;
  bip::mapped_region region;
  BusGuard guard;  // after region: unregistered before the unmap
  void* base() const { return region.get_address(); }
  size_t size() const { return region.get_size(); }

  // True while /dev/shm/NAME is still this segment (the same inode), not one a later session made.
  bool is_at_its_name() const {
    struct stat mine {}, there {};
    return fstat(shm.get_mapping_handle().handle, &mine) == 0 &&
           stat(("/dev/shm/" + name).c_str(), &there) == 0 && mine.st_dev == there.st_dev &&
           mine.st_ino == there.st_ino;
  }
  // Removes /dev/shm/NAME only when it is still this segment: never another session's of the same name.
  void remove_own() const {
    if (!name.empty() && is_at_its_name()) bip::shared_memory_object::remove(name.c_str());
  }

  // Why the first `need` bytes cannot be used ("" when they can): the mapping is shorter, the file was
  // truncated since (fstat), or a page of it already faulted.
  std::string check(uint64_t need) const {
    bip::offset_t now = 0;
    if (guard.faulted()) return "was truncated while in use (a page of it faulted)";
    if (!shm.get_size(now) || now < 0 || static_cast<uint64_t>(now) < std::min<uint64_t>(need, size()))
      return "was truncated to " + std::to_string(now) + " bytes while in use";
    if (need > size())
      return "is " + std::to_string(size()) + " bytes, its header needs " + std::to_string(need);
    return {};
  }

  static Segment create(const std::string& name, size_t bytes) {
    bip::permissions perm(0600);
    bip::shared_memory_object shm(bip::create_only, name.c_str(), bip::read_write, perm);
    shm.truncate(static_cast<bip::offset_t>(bytes));
    bip::mapped_region region(shm, bip::read_write);
    BusGuard guard(region.get_address(), region.get_size());
    Segment s{name, std::move(shm), std::move(region), std::move(guard)};
    std::memset(s.base(), 0, bytes);
    return s;
  }
  // nullopt when the segment does not exist; throws (bad_input) when another user owns it.
  static std::optional<Segment> open(const std::string& name) {
    try {
      bip::shared_memory_object shm(bip::open_only, name.c_str(), bip::read_write);
      struct stat st {};
      if (fstat(shm.get_mapping_handle().handle, &st) != 0) return std::nullopt;
      if (const std::string why = squatted(name, st); !why.empty()) refuse_squatted(why);
      bip::offset_t size = 0;
      if (!shm.get_size(size) || size == 0) return std::nullopt;
      bip::mapped_region region(shm, bip::read_write);
      BusGuard guard(region.get_address(), region.get_size());
      return Segment{name, std::move(shm), std::move(region), std::move(guard)};
    } catch (const bip::interprocess_exception&) {
      return std::nullopt;
    }
  }
};

// Bumps a heartbeat every kBeatInterval until stopped.
class Heartbeat {
 public:
  explicit Heartbeat(std::atomic<int64_t>& beat) : beat_(beat), thread_([this] { run(); }) {}
  ~Heartbeat() {
    stop_.store(true);
    thread_.join();
  }

 private:
  void run() {
    while (!stop_.load()) {
      beat_.store(now_ns(), std::memory_order_release);
      std::this_thread::sleep_for(kBeatInterval);
    }
  }
  std::atomic<int64_t>& beat_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

DataHeader* header_of(const Segment& s) { return static_cast<DataHeader*>(s.base()); }
template <class T>
T* at(const Segment& s, size_t offset) {
  return reinterpret_cast<T*>(static_cast<char*>(s.base()) + offset);
}

// A copy of a data segment's header with every field checked against the mapping (DESIGN §3: all that
// is read from shared memory is untrusted): `triangles` as declared, the layout of `capacity` inside the
// segment, count <= capacity, corrections <= max_corrections(capacity). Throws bad_input naming `who` and
// the field; use only the copy, never the header again.
struct CheckedHeader {
  DataHeader h;
  DataLayout layout;
};
CheckedHeader checked_header(const Segment& seg, uint64_t triangles, const std::string& who) {
  auto bad = [&](const std::string& why) {
    throw TransportError(TransportError::Kind::bad_input, {},
                         who + ": data segment " + seg.name + ": " + why);
  };
  if (const std::string why = seg.check(sizeof(DataHeader)); !why.empty())
    bad("field 'bytes': the segment " + why);
  CheckedHeader c{};
  std::memcpy(&c.h, seg.base(), sizeof c.h);
  const DataHeader& h = c.h;
  if (h.magic != kDataMagic) bad("field 'magic': not a drench data segment");
  if (h.triangles != triangles)
    bad("field 'triangles' is " + std::to_string(h.triangles) + ", the declaration has " +
        std::to_string(triangles));
  const std::optional<DataLayout> l = data_layout(h.capacity, h.triangles);
  if (!l) bad("field 'capacity' is " + std::to_string(h.capacity) + ": its arrays do not fit in 64 bits");
  if (l->bytes > seg.size())
    bad("field 'capacity' is " + std::to_string(h.capacity) + ": it needs " + std::to_string(l->bytes) +
        " bytes, the segment has " + std::to_string(seg.size()));
  if (h.bytes != l->bytes)
    bad("field 'bytes' is " + std::to_string(h.bytes) + ", the layout of its capacity is " +
        std::to_string(l->bytes));
  if (const std::string why = seg.check(l->bytes); !why.empty()) bad("field 'bytes': the segment " + why);
  if (h.count > h.capacity)
    bad("field 'count' is " + std::to_string(h.count) + ", more than the capacity " +
        std::to_string(h.capacity));
  if (h.corrections > max_corrections(h.capacity))
    bad("field 'corrections' is " + std::to_string(h.corrections) + ", more than the segment holds (" +
        std::to_string(max_corrections(h.capacity)) + ")");
  const uint64_t samples = (l->bytes - l->react) / 24;
  if (h.boundary > samples)
    bad("field 'boundary' is " + std::to_string(h.boundary) + ", more than the segment holds (" +
        std::to_string(samples) + ")");
  if (h.reactions > samples)
    bad("field 'reactions' is " + std::to_string(h.reactions) + ", more than the segment holds (" +
        std::to_string(samples) + ")");
  c.layout = *l;
  return c;
}

// A session run's id: 64 random bits (never 0, which a zeroed segment holds).
uint64_t random_nonce() {
  uint64_t n = 0;
  while (n == 0)
    if (getrandom(&n, sizeof n, 0) != static_cast<ssize_t>(sizeof n)) n = static_cast<uint64_t>(now_ns()) ^ getpid();
  return n;
}

// A peer's heartbeat from the future cannot be a clock's: a third process wrote it.
bool beat_from_future(const std::atomic<int64_t>& beat, std::chrono::milliseconds limit) {
  return beat.load(std::memory_order_acquire) - now_ns() > std::chrono::nanoseconds(limit).count();
}

// ---------------------------------------------------------------------------------------------------
class ShmParticipant final : public ParticipantLink {
 public:
  ShmParticipant(const Uri& uri, const Deadlines& d) : session_(uri.session), limits_(d) {}
  ~ShmParticipant() override {
    if (slot_ >= 0) leave(failure_.empty() ? "participant link destroyed" : failure_);
  }

  Welcome join(const Declaration& d) override {
    decl_ = d;
    const std::string who = "participant '" + d.name + "'";
    if (!valid_name(d.name))
      throw TransportError(TransportError::Kind::bad_input, {},
                           who + ": field 'name' must be 1-47 of [A-Za-z0-9_-]");
    // The daemon may start after us: wait for its control segment.
    const auto start = Clock::now();
    for (;;) {
      if (auto s = Segment::open(control_name(session_)); s && s->size() >= sizeof(Control)) {
        auto* c = static_cast<Control*>(s->base());
        if (c->magic == kControlMagic && !peer_dead(c->daemon_pid, c->daemon_beat_ns, limits_.heartbeat) &&
            c->session_state.load() == kJoining) {
          daemon_pid_ = c->daemon_pid.load();
          nonce_ = c->nonce;
          control_seg_ = std::move(*s);
          break;
        }
      }
      if (Clock::now() - start > limits_.join)
        throw TransportError(TransportError::Kind::timeout, kDaemon,
                             who + ": no drench-coupler for session '" + session_ + "' within " +
                                 std::to_string(limits_.join.count()) + " ms");
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    control_ = static_cast<Control*>(control_seg_.base());
    if (control_->version != kProtocolVersion)
      throw TransportError(TransportError::Kind::refused, kDaemon,
                           who + ": drench-coupler speaks shared-memory protocol " +
                               std::to_string(control_->version) + ", this participant " +
                               std::to_string(kProtocolVersion));
    // Claim a free slot.
    for (int i = 0; i < kMaxSlots && slot_ < 0; ++i) {
      uint32_t expected = kFree;
      if (control_->slot[i].state.compare_exchange_strong(expected, kClaimed)) slot_ = i;
    }
    if (slot_ < 0)
      throw TransportError(TransportError::Kind::refused, kDaemon,
                           who + ": session '" + session_ + "' has no free participant slot");
    Slot& s = control_->slot[slot_];
    s.pid.store(getpid());
    s.beat_ns.store(now_ns());
    s.published.store(0);
    s.corrected.store(0);
    s.generation.store(0);
    copy_name(s.name, sizeof s.name, d.name);
    copy_name(s.message, sizeof s.message, "");
    heartbeat_.emplace(s.beat_ns);
    map_generation(std::max<uint64_t>(d.points, 1), 0);
    s.state.store(kDeclared, std::memory_order_release);
    ring(control_->daemon_bell);
    wait_until(
        s.bell, [&] { return s.state.load(std::memory_order_acquire) != kDeclared; }, [&] { check_daemon(); },
        limits_.join, kDaemon, "accepting " + who, limits_.cancel, last_check_);
    if (s.state.load() == kRefused) {
      const std::string why = read_name(s.message, sizeof s.message);
      release_slot();
      throw TransportError(TransportError::Kind::refused, kDaemon, why);
    }
    accepted_ = true;
    return Welcome{control_->windows, control_->t0, control_->dt0};
  }

  std::optional<WindowInfo> next_window() override {
    const uint64_t want = window_ + 1;
    wait_until(
        control_->window_bell,
        [&] {
          return control_->window_seq.load(std::memory_order_acquire) >= want ||
                 control_->session_state.load(std::memory_order_acquire) >= kFinished;
        },
        [&] { check_daemon(); }, limits_.window, kDaemon, "announcing window " + std::to_string(window_),
        limits_.cancel, last_check_);
    if (control_->window_seq.load(std::memory_order_acquire) >= want) {
      window_ = want;
      boundary_ = {};
      return WindowInfo{window_ - 1, control_->t, control_->dt};
    }
    check_daemon();  // aborted: throws with the daemon's message
    return std::nullopt;
  }

  StateBuffers state(uint64_t n) override {
    if (const std::string why = state_size_refusal(n); !why.empty()) bad(why);
    if (n > capacity_) map_generation(std::max(n, std::min(2 * capacity_, kMaxPoints)), gen_ + 1);
    count_ = n;
    reactions_ = 0;
    return StateBuffers{{at<double>(data_, layout_.x0), 3 * n},
                        {at<double>(data_, layout_.x1), 3 * n},
                        {at<double>(data_, layout_.w), n}};
  }

  std::span<double> reactions(uint64_t m) override {
    const uint64_t room = (layout_.bytes - layout_.react) / 24;
    if (m > room)
      bad("reactions(" + std::to_string(m) + "): the data segment holds " + std::to_string(room) +
          (decl_.triangles.empty() ? "" : " (only a fluid sends reactions)"));
    reactions_ = m;
    return {at<double>(data_, layout_.react), 3 * m};
  }

  void publish() override {
    // A segment truncated under the solver's writes (the SIGBUS handler took its pages) must not count.
    if (const std::string why = data_.check(layout_.bytes); !why.empty())
      bad("data segment " + data_.name + ": field 'bytes': the segment " + why);
    DataHeader* h = header_of(data_);
    h->count = count_;
    h->reactions = reactions_;
    h->window = window_ - 1;
    Slot& s = control_->slot[slot_];
    s.published.store(++published_, std::memory_order_release);
    ring(control_->daemon_bell);
  }

  std::span<const WireCorrection> corrections() override {
    Slot& s = control_->slot[slot_];
    wait_until(
        s.bell, [&] { return s.corrected.load(std::memory_order_acquire) >= published_; },
        [&] { check_daemon(); }, limits_.window, kDaemon,
        "corrections of window " + std::to_string(window_ - 1), limits_.cancel, last_check_);
    if (const uint64_t c = s.corrected.load(std::memory_order_acquire); c != published_)
      bad("control segment: field 'corrected' is " + std::to_string(c) + ", expected " +
          std::to_string(published_));
    CheckedHeader c;
    try {
      c = checked_header(data_, decl_.triangles.size(), "participant '" + decl_.name + "'");
    } catch (const TransportError& e) {
      failure_ = e.what();
      throw;
    }
    if (c.h.capacity != capacity_)
      bad("data segment " + data_.name + ": field 'capacity' is " + std::to_string(c.h.capacity) +
          ", this participant made it " + std::to_string(capacity_));
    repeat_ = decl_.repeats ? static_cast<uint32_t>(std::min<uint64_t>(c.h.repeat, UINT32_MAX)) : 0;
    boundary_ = {at<const double>(data_, layout_.bnd), kBoundaryValues * c.h.boundary};
    return {at<const WireCorrection>(data_, layout_.corr), c.h.corrections};
  }

  std::span<const double> boundary() const override { return boundary_; }

  uint32_t repeat() const override { return repeat_; }

  void leave(const std::string& error) override {
    if (slot_ < 0) return;
    Slot& s = control_->slot[slot_];
    copy_name(s.message, sizeof s.message, error);
    s.state.store(kLeft, std::memory_order_release);
    ring(control_->daemon_bell);
    heartbeat_.reset();
    data_.remove_own();
    // A daemon that died cannot remove its control block: the last one out does, but only while the
    // name is still this session run's (a participant resumed after SIGSTOP may find a new session there).
    if (peer_dead(control_->daemon_pid, control_->daemon_beat_ns, limits_.heartbeat) && session_still_ours())
      remove_session_segments(session_);
    slot_ = -1;
  }

 private:
  void map_generation(uint64_t capacity, uint64_t gen) {
    const std::optional<DataLayout> layout = data_layout(capacity, decl_.triangles.size());
    if (!layout) bad("state(" + std::to_string(capacity) + "): that many points do not fit in memory");
    const DataLayout& l = *layout;
    // A segment larger than /dev/shm's free space fails page by page while it is filled (SIGBUS).
    if (struct statvfs fs {}; statvfs("/dev/shm", &fs) == 0 && l.bytes / fs.f_frsize >= fs.f_bavail)
      bad("state(" + std::to_string(capacity) + "): its data segment needs " + std::to_string(l.bytes >> 20) +
          " MiB, /dev/shm has " + std::to_string((fs.f_bavail * fs.f_frsize) >> 20) + " MiB free");
    const std::string name = data_name(session_, slot_, gen);
    bip::shared_memory_object::remove(name.c_str());  // a stale one of a dead process of this session run
    Segment seg = Segment::create(name, l.bytes);
    DataHeader* h = header_of(seg);
    h->magic = kDataMagic;
    h->protocol_version = decl_.protocol_version;
    h->library_version = decl_.library_version;
    h->role = static_cast<uint32_t>(decl_.role);
    h->capacity = capacity;
    h->declared_points = decl_.points;
    h->flags = decl_.repeats ? 1 : 0;
    h->triangles = decl_.triangles.size();
    h->bytes = l.bytes;
    if (!decl_.triangles.empty())
      std::memcpy(at<char>(seg, l.tri), decl_.triangles.data(), 12 * decl_.triangles.size());
    data_.remove_own();
    data_ = std::move(seg);
    capacity_ = capacity;
    layout_ = l;
    gen_ = gen;
    control_->slot[slot_].generation.store(gen, std::memory_order_release);
  }

  // True when /dev/shm still holds this participant's control segment (the same inode; failing that, a
  // segment of this session run's nonce), not one of a later session run on the same name.
  bool session_still_ours() const {
    if (control_seg_.is_at_its_name()) return true;
    try {
      const auto now = Segment::open(control_name(session_));
      return now && now->size() >= sizeof(Control) && static_cast<const Control*>(now->base())->nonce == nonce_;
    } catch (const TransportError&) {  // another user's segment: certainly not ours
      return false;
    }
  }

  // Throws when the daemon died, aborted the session, or the control segment says what no daemon writes.
  void check_daemon() {
    check_control();
    const uint32_t st = control_->session_state.load(std::memory_order_acquire);
    if (st == kAborted)
      throw TransportError(TransportError::Kind::aborted, kDaemon,
                           "drench-coupler aborted the session: " + read_name(control_->message, sizeof control_->message));
    if (const std::string why = peer_failure(control_->daemon_pid, control_->daemon_beat_ns, limits_.heartbeat);
        !why.empty())
      throw TransportError(TransportError::Kind::peer_died, kDaemon, "drench-coupler " + why);
  }

  // The control segment's fields against what this participant knows (DESIGN §3: shared memory is untrusted).
  void check_control() {
    auto field = [&](const char* name, uint64_t is, const std::string& expected) {
      bad("control segment: field '" + std::string(name) + "' is " + std::to_string(is) + ", expected " +
          expected);
    };
    if (const std::string why = control_seg_.check(sizeof(Control)); !why.empty())
      bad("control segment: field 'bytes': the segment " + why);
    if (control_->magic != kControlMagic) field("magic", control_->magic, "the drench magic");
    if (const uint32_t st = control_->session_state.load(); st > kAborted) field("session_state", st, "0..3");
    if (const int32_t p = control_->daemon_pid.load(); p != daemon_pid_)
      field("daemon_pid", static_cast<uint32_t>(p), std::to_string(daemon_pid_));
    if (control_->nonce != nonce_) field("nonce", control_->nonce, std::to_string(nonce_));
    if (beat_from_future(control_->daemon_beat_ns, limits_.heartbeat))
      field("daemon_beat_ns", static_cast<uint64_t>(control_->daemon_beat_ns.load()),
            "a time not in the future");
    if (!accepted_) return;
    const Slot& s = control_->slot[slot_];
    if (const uint32_t st = s.state.load(); st != kAccepted)
      field("slot.state", st, std::to_string(kAccepted));
    if (const uint64_t w = control_->window_seq.load(); w < window_ || w > window_ + 1)
      field("window_seq", w, std::to_string(window_) + " or " + std::to_string(window_ + 1));
    if (const uint64_t c = s.corrected.load(); c > published_ || c + 1 < published_)
      field("slot.corrected", c, "at most " + std::to_string(published_));
  }

  // Throws bad_input; the message is also what the daemon is told when this link is destroyed.
  [[noreturn]] void bad(const std::string& why) {
    failure_ = "participant '" + decl_.name + "': " + why;
    throw TransportError(TransportError::Kind::bad_input, {}, failure_);
  }

  void release_slot() {
    heartbeat_.reset();
    data_.remove_own();
    control_->slot[slot_].state.store(kFree, std::memory_order_release);
    slot_ = -1;
  }

  std::string session_;
  Deadlines limits_;
  Declaration decl_;
  Segment control_seg_, data_;
  Control* control_ = nullptr;
  int slot_ = -1;
  int32_t daemon_pid_ = 0;
  uint64_t nonce_ = 0;  // the session run's, read at join
  bool accepted_ = false;
  uint64_t gen_ = 0, window_ = 0, count_ = 0, capacity_ = 0, published_ = 0, reactions_ = 0;
  uint32_t repeat_ = 0;
  std::span<const double> boundary_;  // the last corrections' boundary samples
  DataLayout layout_{};
  std::string failure_;
  Clock::time_point last_check_{};
  std::optional<Heartbeat> heartbeat_;
};

// ---------------------------------------------------------------------------------------------------
class ShmCoupler final : public CouplerLink {
 public:
  ShmCoupler(const Uri& uri, const Deadlines& d) : session_(uri.session), limits_(d) {
    const std::string name = control_name(session_);
    check_session_owned(session_);  // another user's segment under this name is never touched
    if (auto old = Segment::open(name); old && old->size() >= sizeof(Control)) {
      auto* c = static_cast<Control*>(old->base());
      if (c->magic == kControlMagic && !peer_dead(c->daemon_pid, c->daemon_beat_ns, limits_.heartbeat))
        throw TransportError(TransportError::Kind::refused, kDaemon,
                             "session '" + session_ + "' is in use by drench-coupler pid " +
                                 std::to_string(c->daemon_pid.load()));
    }
    remove_session_segments(session_);  // reclaim what a dead session left behind
    control_seg_ = Segment::create(name, sizeof(Control));
    control_ = new (control_seg_.base()) Control{};
    control_->daemon_pid.store(getpid());
    control_->daemon_beat_ns.store(now_ns());
    heartbeat_.emplace(control_->daemon_beat_ns);
    control_->version = kProtocolVersion;
    control_->slots = kMaxSlots;
    control_->nonce = random_nonce();
    std::atomic_thread_fence(std::memory_order_release);
    control_->magic = kControlMagic;
  }
  ~ShmCoupler() override {
    if (!finished_) finish("drench-coupler stopped");
  }

  std::vector<Member> accept(const std::vector<std::string>& expected, const Welcome& w) override {
    control_->windows = w.windows;
    control_->t0 = w.t0;
    control_->dt0 = w.dt;
    members_.clear();
    members_.resize(expected.size());
    std::vector<Member> out(expected.size());
    size_t accepted = 0;
    const auto start = Clock::now();
    while (accepted < expected.size()) {
      const uint32_t seen = control_->daemon_bell.load(std::memory_order_acquire);
      for (int i = 0; i < kMaxSlots; ++i) {
        Slot& s = control_->slot[i];
        if (s.state.load(std::memory_order_acquire) != kDeclared) continue;
        Declaration d;
        const std::string why = read_declaration(i, d);
        size_t index = expected.size();
        std::string refusal = why;
        if (refusal.empty()) {
          index = std::find(expected.begin(), expected.end(), d.name) - expected.begin();
          if (index == expected.size())
            refusal = "participant '" + d.name + "': field 'name': the scene has no participant of that name";
          else if (members_[index].slot >= 0)
            refusal = "participant '" + d.name + "': field 'name': a participant of that name already joined (pid " +
                      std::to_string(members_[index].pid) + ")";
        }
        if (!refusal.empty()) {
          copy_name(s.message, sizeof s.message, refusal);
          s.state.store(kRefused, std::memory_order_release);
          ring(s.bell);
          refusals_.push_back(refusal);
          continue;
        }
        members_[index].slot = i;
        members_[index].pid = s.pid.load();
        members_[index].name = d.name;
        members_[index].triangles = d.triangles.size();
        out[index] = Member{d, members_[index].pid};
        s.state.store(kAccepted, std::memory_order_release);
        ring(s.bell);
        ++accepted;
      }
      for (const MemberState& m : members_)
        if (m.slot >= 0) check_member(m);
      if (limits_.cancel && *limits_.cancel)
        throw TransportError(TransportError::Kind::aborted, {}, "interrupted while waiting for participants");
      if (accepted == expected.size()) break;
      if (Clock::now() - start > limits_.join) {
        std::string missing;
        for (size_t i = 0; i < expected.size(); ++i)
          if (members_[i].slot < 0) missing += (missing.empty() ? "" : ", ") + expected[i];
        throw TransportError(TransportError::Kind::timeout, missing,
                             "participants did not join within " + std::to_string(limits_.join.count()) +
                                 " ms: " + missing);
      }
      futex_wait(control_->daemon_bell, seen, std::chrono::microseconds(20'000));
    }
    control_->session_state.store(kRunning, std::memory_order_release);
    return out;
  }

  void begin_window(const WindowInfo& w) override {
    control_->t = w.t;
    control_->dt = w.dt;
    window_ = w.index + 1;
    control_->window_seq.store(window_, std::memory_order_release);
    ring(control_->window_bell);
  }

  StateView gather(size_t i) override {
    MemberState& m = members_.at(i);
    Slot& s = control_->slot[m.slot];
    wait_until(
        control_->daemon_bell, [&] { return s.published.load(std::memory_order_acquire) > m.answered; },
        [&] { check_member(m); }, limits_.window, m.name, "state of window " + std::to_string(window_ - 1),
        limits_.cancel, last_check_);
    if (const uint64_t p = s.published.load(std::memory_order_acquire); p != m.answered + 1)
      bad(m, "control segment: field 'published' is " + std::to_string(p) + ", expected " +
                 std::to_string(m.answered + 1));
    m.gathered = m.answered + 1;
    const uint64_t gen = s.generation.load(std::memory_order_acquire);
    if (!m.data || gen != m.generation) {
      m.data = Segment::open(data_name(session_, m.slot, gen));
      m.generation = gen;
      if (!m.data)
        bad(m, "control segment: field 'generation': data segment generation " + std::to_string(gen) +
                   " does not exist");
      m.capacity = checked_header(*m.data, m.triangles, "participant '" + m.name + "'").h.capacity;
    }
    const CheckedHeader c = checked(m);
    const uint64_t n = c.h.count;
    return StateView{c.h.window,
                     {at<const double>(*m.data, c.layout.x0), 3 * n},
                     {at<const double>(*m.data, c.layout.x1), 3 * n},
                     {at<const double>(*m.data, c.layout.w), n},
                     {at<const double>(*m.data, c.layout.react), 3 * c.h.reactions}};
  }

  void scatter(size_t i, std::span<const WireCorrection> c, uint32_t repeat,
               std::span<const double> boundary) override {
    MemberState& m = members_.at(i);
    const CheckedHeader h = checked(m);  // again: a third process may have written it since gather()
    if (c.size() > max_corrections(h.h.capacity)) bad(m, "more corrections than the segment holds");
    const uint64_t samples = boundary.size() / kBoundaryValues;
    if (samples > (h.layout.bytes - h.layout.react) / 24 || boundary.size() % kBoundaryValues != 0)
      bad(m, "more boundary samples than the segment holds (only a fluid takes them)");
    std::memcpy(at<WireCorrection>(*m.data, h.layout.corr), c.data(), c.size_bytes());
    if (samples) std::memcpy(at<double>(*m.data, h.layout.bnd), boundary.data(), boundary.size_bytes());
    header_of(*m.data)->boundary = samples;
    header_of(*m.data)->corrections = c.size();
    header_of(*m.data)->repeat = repeat;
    Slot& s = control_->slot[m.slot];
    m.answered = m.gathered;
    s.corrected.store(m.answered, std::memory_order_release);
    ring(s.bell);
  }

  void finish(const std::string& error) override {
    if (finished_) return;
    finished_ = true;
    copy_name(control_->message, sizeof control_->message, error);
    control_->session_state.store(error.empty() ? kFinished : kAborted, std::memory_order_release);
    ring(control_->window_bell);
    for (int i = 0; i < kMaxSlots; ++i) ring(control_->slot[i].bell);
    // Give live participants a moment to see the end and leave; they remove their own segments.
    const auto start = Clock::now();
    for (;;) {
      bool waiting = false;
      for (const MemberState& m : members_) {
        if (m.slot < 0) continue;
        const Slot& s = control_->slot[m.slot];
        if (s.state.load() == kAccepted && !peer_dead(s.pid, s.beat_ns, limits_.heartbeat)) waiting = true;
      }
      if (!waiting || Clock::now() - start > std::chrono::milliseconds(500)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    heartbeat_.reset();
    for (MemberState& m : members_) m.data.reset();
    // A daemon resumed after SIGSTOP may find a later session run on its name: that one's segments stay.
    if (control_seg_.is_at_its_name()) remove_session_segments(session_);
  }

 private:
  struct MemberState {
    int slot = -1;
    int pid = 0;
    std::string name;
    uint64_t triangles = 0;
    uint64_t generation = 0, capacity = 0;
    uint64_t gathered = 0, answered = 0;  // the slot's `published` count last gathered / answered
    std::optional<Segment> data;
  };

  // Reads slot i's declaration from its data segment; returns why it is unusable, or "".
  std::string read_declaration(int i, Declaration& d) {
    Slot& s = control_->slot[i];
    d.name = read_name(s.name, sizeof s.name);
    const std::string who = "participant '" + d.name + "': ";
    auto seg = Segment::open(data_name(session_, i, s.generation.load()));
    if (!seg || seg->size() < sizeof(DataHeader)) return who + "field 'segment': its data segment is missing";
    DataHeader h;
    std::memcpy(&h, seg->base(), sizeof h);
    CheckedHeader c;
    try {
      c = checked_header(*seg, h.triangles, "participant '" + d.name + "'");  // its triangles as it says
    } catch (const TransportError& e) {
      return e.what();
    }
    d.protocol_version = c.h.protocol_version;
    d.library_version = c.h.library_version;
    d.role = static_cast<Role>(c.h.role);
    d.points = c.h.declared_points;
    d.repeats = (c.h.flags & 1) != 0;
    d.triangles.resize(c.h.triangles);
    if (c.h.triangles)
      std::memcpy(d.triangles.data(), at<const char>(*seg, c.layout.tri), 12 * c.h.triangles);
    return check_declaration(d);
  }

  // Throws when member m left, died, or its slot says what no participant writes (shared memory is
  // untrusted).
  void check_member(const MemberState& m) {
    if (const std::string why = control_seg_.check(sizeof(Control)); !why.empty())
      bad(m, "control segment: field 'bytes': the segment " + why);
    const Slot& s = control_->slot[m.slot];
    auto field = [&](const char* name, uint64_t is, const std::string& expected) {
      bad(m, "control segment: field '" + std::string(name) + "' is " + std::to_string(is) + ", expected " +
                 expected);
    };
    if (const uint32_t st = s.state.load(); st != kAccepted && st != kLeft)
      field("slot.state", st, "accepted or left");
    if (const int32_t p = s.pid.load(); p != m.pid)
      field("slot.pid", static_cast<uint32_t>(p), std::to_string(m.pid));
    if (const uint64_t p = s.published.load(); p < m.answered || p > m.answered + 1)
      field("slot.published", p, std::to_string(m.answered) + " or " + std::to_string(m.answered + 1));
    if (beat_from_future(s.beat_ns, limits_.heartbeat))
      field("slot.beat_ns", static_cast<uint64_t>(s.beat_ns.load()), "a time not in the future");
    if (s.state.load(std::memory_order_acquire) == kLeft) {
      const std::string why = read_name(s.message, sizeof s.message);
      throw TransportError(TransportError::Kind::peer_died, m.name,
                           "participant '" + m.name + "' left the session" + (why.empty() ? "" : ": " + why));
    }
    if (const std::string why = peer_failure(s.pid, s.beat_ns, limits_.heartbeat); !why.empty())
      throw TransportError(TransportError::Kind::peer_died, m.name, "participant '" + m.name + "' " + why);
  }

  [[noreturn]] void bad(const MemberState& m, const std::string& why) {
    throw TransportError(TransportError::Kind::bad_input, m.name, "participant '" + m.name + "': " + why);
  }

  // Member m's header, checked, with the capacity its generation had when first seen.
  CheckedHeader checked(const MemberState& m) {
    CheckedHeader c = checked_header(*m.data, m.triangles, "participant '" + m.name + "'");
    if (c.h.capacity != m.capacity)
      bad(m, "data segment " + m.data->name + ": field 'capacity' is " + std::to_string(c.h.capacity) +
                 ", it was " + std::to_string(m.capacity) + " when the segment appeared");
    return c;
  }

  std::string session_;
  Deadlines limits_;
  Segment control_seg_;
  Control* control_ = nullptr;
  std::optional<Heartbeat> heartbeat_;
  std::vector<MemberState> members_;
  std::vector<std::string> refusals_;
  uint64_t window_ = 0;
  Clock::time_point last_check_{};
  bool finished_ = false;
};

}  // namespace

std::unique_ptr<ParticipantLink> make_shm_participant_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<ShmParticipant>(uri, d);
}
std::unique_ptr<CouplerLink> make_shm_coupler_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<ShmCoupler>(uri, d);
}

}  // namespace drench::transport
