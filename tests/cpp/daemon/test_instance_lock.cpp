// InstanceLock: one servoloopd per control socket and per CAN interface. flock and abstract
// socket names conflict within one process as between two, so the second lock here stands for a
// second daemon (tests/vcan/test_daemon_instances.py runs two real ones).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/instance_lock.hpp"

namespace {

using namespace servoloop;
namespace fs = std::filesystem;

fs::path scratch_dir() {
  static std::atomic<int> n{0};
  return fs::temp_directory_path() / ("servoloop-lock-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
}

daemon::Config config_at(const fs::path& socket, std::initializer_list<const char*> interfaces) {
  daemon::Config c;
  c.socket.path = socket;
  int i = 0;
  for (const char* iface : interfaces) {
    daemon::BusConfig b;
    b.name = "can" + std::to_string(i++);
    b.interface = iface;
    c.buses.push_back(b);
  }
  return c;
}

std::string refusal(const daemon::Config& c) {
  try {
    daemon::InstanceLock second(c);
  } catch (const Error& e) {
    return e.what();
  }
  return "<not refused>";
}

TEST(InstanceLock, ASecondDaemonOnTheSameSocketIsRefusedNamingTheFirstsPid) {
  const fs::path dir = scratch_dir();
  const fs::path socket = dir / "run" / "servoloopd.sock";
  const std::string pid = std::to_string(::getpid());
  {
    const daemon::InstanceLock first(config_at(socket, {"lockcan0"}));
    const fs::perms others = fs::perms::others_all | fs::perms::group_write;
    EXPECT_EQ(fs::status(dir / "run").permissions() & others, fs::perms::none)
        << "a directory it creates is 0750 at most";
    std::ifstream lock(daemon::InstanceLock::lock_path(socket));
    std::string written;
    lock >> written;
    EXPECT_EQ(written, pid) << "the lock file names its holder";
    EXPECT_EQ(refusal(config_at(socket, {"lockcan1"})),
              "another servoloopd (pid " + pid + ") serves the socket '" + socket.string() + "' (it holds " +
                  daemon::InstanceLock::lock_path(socket).string() + ")");
    EXPECT_EQ(refusal(config_at(dir / "other.sock", {"lockcan2", "lockcan0"})),
              "another servoloopd (pid " + pid +
                  ") drives CAN interface lockcan0: two daemons on one bus would both command its drives");
    // A refused lock took nothing: its other interface and socket are free.
    EXPECT_NO_THROW(daemon::InstanceLock(config_at(dir / "other.sock", {"lockcan2"})));
  }
  // Released with the first (as the kernel releases both when a daemon dies).
  EXPECT_NO_THROW(daemon::InstanceLock(config_at(socket, {"lockcan0"})));
  fs::remove_all(dir);
}

TEST(InstanceLock, ALockFileThatIsASymlinkIsNotFollowed) {
  const fs::path dir = scratch_dir();
  fs::create_directories(dir);
  const fs::path socket = dir / "s.sock";
  fs::create_symlink(dir / "elsewhere", daemon::InstanceLock::lock_path(socket));
  const std::string why = refusal(config_at(socket, {}));
  EXPECT_NE(why.find("cannot open the lock file"), std::string::npos) << why;
  EXPECT_FALSE(fs::exists(dir / "elsewhere")) << "nothing was created through the link";
  fs::remove_all(dir);
}

}  // namespace
