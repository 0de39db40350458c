// TelemetryWriter on real files: a file already at the path is renamed aside byte for byte, never
// truncated; a symlink, a directory or a FIFO at the path is refused and left as it was; write
// errors (a real EFBIG from RLIMIT_FSIZE) are counted with the rows they cost while draining
// goes on; sync() reaches fsync.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/daemon/telemetry_writer.hpp"

namespace {

using namespace servoloop;
namespace fs = std::filesystem;
using daemon::TelemetryWriter;

constexpr const char* kHeader =
    "t_s,cycle,wake_latency_us,compute_us,state,fault,j.setpoint,j.position,j.velocity,j.torque,j.command,"
    "j.feedback_age\n";

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// 2026-12-18 13:15:02 UTC, given to a file as its modification time.
constexpr std::time_t kMtime = 1797599702;

void set_mtime(const fs::path& p, std::time_t t) {
  const timespec times[2] = {{t, 0}, {t, 0}};
  ASSERT_EQ(::utimensat(AT_FDCWD, p.c_str(), times, 0), 0) << std::strerror(errno);
}

// Records for cycles first.. first+n-1 of one running joint, pushed into `ring`.
void push_records(SpscRing<rt::TelemetryRecord>& ring, std::uint64_t first, std::size_t n) {
  for (std::size_t k = 0; k < n; ++k) {
    rt::TelemetryRecord r;
    r.cycle = first + k;
    r.t_ns = static_cast<std::int64_t>(r.cycle) * 1'000'000;
    r.state = rt::LoopState::kRunning;
    r.joint_count = 1;
    r.joints[0].position_rad = 0.001 * static_cast<double>(r.cycle);
    ASSERT_TRUE(ring.push(r));
  }
}

// The cycle column of each data row.
std::vector<std::uint64_t> cycles_in(const fs::path& csv) {
  std::vector<std::uint64_t> cycles;
  const std::vector<std::string> lines = lines_of(read_file(csv));
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::size_t at = lines[i].find(',') + 1;
    cycles.push_back(std::stoull(lines[i].substr(at, lines[i].find(',', at) - at)));
  }
  return cycles;
}

std::vector<std::string> entries_of(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// The working directory, changed for the scope.
class WorkingDirectory {
 public:
  explicit WorkingDirectory(const fs::path& dir) : saved_(fs::current_path()) { fs::current_path(dir); }
  ~WorkingDirectory() { fs::current_path(saved_); }
  WorkingDirectory(const WorkingDirectory&) = delete;
  WorkingDirectory& operator=(const WorkingDirectory&) = delete;

 private:
  fs::path saved_;
};

class TelemetryFile : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("servoloop-telemetry-" + std::to_string(::getpid()) + "-" + info->name());
    fs::remove_all(dir_);
    fs::create_directory(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
  fs::path csv_ = "telemetry.csv";  // the CSV's name in dir_
  fs::path path() const { return dir_ / csv_; }
  SpscRing<rt::TelemetryRecord> ring_{1024};
};

TEST_F(TelemetryFile, AFileAlreadyThereIsRenamedAsideByteIdenticalAndTheNewOneStartsWithTheHeader) {
  const std::string previous = std::string("t_s,cycle\n0.0,1\n0.001,2\0\xff partial", 28);
  write_file(path(), previous);
  set_mtime(path(), kMtime);
  TelemetryWriter writer(path(), {"j"});
  const fs::path rotated = dir_ / "telemetry.20261218T131502Z.csv";
  EXPECT_EQ(writer.counters().rotated_to, rotated);
  EXPECT_EQ(writer.counters().path, path());
  EXPECT_EQ(read_file(rotated), previous);
  EXPECT_EQ(read_file(path()), kHeader) << "on disk before the first row";
  struct stat st {};
  ASSERT_EQ(::lstat(path().c_str(), &st), 0);
  EXPECT_TRUE(S_ISREG(st.st_mode));
  EXPECT_EQ(st.st_mode & 0137, 0u) << "0640 at most: " << std::oct << (st.st_mode & 0777);

  push_records(ring_, 10, 3);
  EXPECT_EQ(writer.drain(ring_), 3u);
  EXPECT_EQ(cycles_in(path()), (std::vector<std::uint64_t>{10, 11, 12})) << "drain writes its rows out";
  EXPECT_EQ(writer.counters().records, 3u);
  EXPECT_EQ(writer.counters().rows_written, 3u);
  EXPECT_EQ(writer.counters().rows_lost, 0u);
  EXPECT_EQ(writer.counters().write_errors, 0u);
  EXPECT_EQ(writer.counters().bytes_written, fs::file_size(path()));
  EXPECT_EQ(entries_of(dir_), (std::vector<std::string>{"telemetry.20261218T131502Z.csv", "telemetry.csv"}));
}

TEST_F(TelemetryFile, RotationsInTheSameSecondGetNumberedNamesAndNothingIsOverwritten) {
  write_file(path(), "first run\n");
  set_mtime(path(), kMtime);
  std::vector<fs::path> rotated;
  std::vector<std::string> contents = {"first run\n"};
  for (int run = 0; run < 3; ++run) {
    {
      TelemetryWriter writer(path(), {"j"});
      rotated.push_back(writer.counters().rotated_to);
      push_records(ring_, 100 * static_cast<std::uint64_t>(run), static_cast<std::size_t>(run) + 1);
      writer.drain(ring_);
    }
    contents.push_back(read_file(path()));
    set_mtime(path(), kMtime);  // the same second as the one before
  }
  EXPECT_EQ(rotated, (std::vector<fs::path>{dir_ / "telemetry.20261218T131502Z.csv",
                                            dir_ / "telemetry.20261218T131502Z-1.csv",
                                            dir_ / "telemetry.20261218T131502Z-2.csv"}));
  for (std::size_t i = 0; i < rotated.size(); ++i) EXPECT_EQ(read_file(rotated[i]), contents[i]) << rotated[i];
  EXPECT_EQ(contents[3], read_file(path()));
  EXPECT_EQ(lines_of(contents[3]).size(), 1u + 3u) << "the third run's header and 3 rows";
}

TEST_F(TelemetryFile, NamesWithoutAnExtensionOrInTheWorkingDirectoryRotateBesideThemselves) {
  csv_ = "run";
  write_file(path(), "x\n");
  set_mtime(path(), kMtime);
  {
    const WorkingDirectory in(dir_);
    TelemetryWriter writer("run", {"j"});
    EXPECT_EQ(writer.counters().rotated_to, fs::path("run.20261218T131502Z"));
  }
  EXPECT_EQ(read_file(dir_ / "run.20261218T131502Z"), "x\n");
  EXPECT_EQ(read_file(path()), kHeader);
}

void expect_refused(const fs::path& path, const std::string& what) {
  try {
    TelemetryWriter writer(path, {"j"});
    ADD_FAILURE() << "no error for " << path;
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "telemetry: '" + path.string() + "' is " + what +
                                         " (telemetry.csv / --csv must name a regular file, which is renamed "
                                         "aside, or nothing)");
  }
}

TEST_F(TelemetryFile, ASymlinkIsRefusedNeitherFollowedNorRenamed) {
  const fs::path target = dir_ / "precious.csv";
  write_file(target, "keep me\n");
  fs::create_symlink(target, path());
  expect_refused(path(), "a symbolic link; not following it");
  EXPECT_TRUE(fs::is_symlink(path()));
  EXPECT_EQ(fs::read_symlink(path()), target);
  EXPECT_EQ(read_file(target), "keep me\n");
  // Dangling: fopen("w") would have created the target.
  const fs::path missing = dir_ / "elsewhere.csv";
  fs::remove(path());
  fs::create_symlink(missing, path());
  expect_refused(path(), "a symbolic link; not following it");
  EXPECT_FALSE(fs::exists(fs::symlink_status(missing)));
  EXPECT_EQ(entries_of(dir_), (std::vector<std::string>{"precious.csv", "telemetry.csv"}));
}

TEST_F(TelemetryFile, ADirectoryOrAFifoIsRefusedAndLeftAsItWas) {
  fs::create_directory(path());
  write_file(path() / "inside", "x");
  expect_refused(path(), "a directory; not writing to it");
  EXPECT_TRUE(fs::is_directory(path()));
  EXPECT_EQ(entries_of(path()), std::vector<std::string>{"inside"});
  fs::remove_all(path());
  ASSERT_EQ(::mkfifo(path().c_str(), 0600), 0) << std::strerror(errno);
  expect_refused(path(), "a FIFO; not writing to it");
  EXPECT_TRUE(fs::is_fifo(path()));
  EXPECT_EQ(entries_of(dir_), std::vector<std::string>{"telemetry.csv"});
}

// RLIMIT_FSIZE for the scope, with SIGXFSZ ignored so that the write fails with EFBIG instead of
// killing the process; both restored after.
class FileSizeLimit {
 public:
  FileSizeLimit() {
    ::getrlimit(RLIMIT_FSIZE, &saved_);
    old_handler_ = ::signal(SIGXFSZ, SIG_IGN);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &saved_);
    ::signal(SIGXFSZ, old_handler_);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;
  void set(std::uint64_t bytes) {
    const rlimit l{static_cast<rlim_t>(bytes), saved_.rlim_max};
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &l), 0) << std::strerror(errno);
  }
  void lift() { ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &saved_), 0); }

 private:
  rlimit saved_{};
  sighandler_t old_handler_{};
};

TEST_F(TelemetryFile, WriteErrorsAreCountedWithTheRowsTheyCostAndDrainingGoesOn) {
  TelemetryWriter writer(path(), {"j"});
  const std::uint64_t header = writer.counters().bytes_written;
  ASSERT_EQ(header, std::strlen(kHeader));
  FileSizeLimit limit;
  limit.set(header);  // not one byte more: every write fails
  push_records(ring_, 0, 100);
  EXPECT_EQ(writer.drain(ring_), 100u) << "the ring is drained whatever the file does";
  EXPECT_EQ(writer.counters().rows_lost, 100u);
  EXPECT_EQ(writer.counters().rows_written, 0u);
  EXPECT_EQ(writer.counters().write_errors, 1u);
  EXPECT_EQ(writer.counters().last_error, std::string("write: ") + std::strerror(EFBIG));
  push_records(ring_, 100, 50);
  EXPECT_EQ(writer.drain(ring_), 50u);
  EXPECT_EQ(writer.counters().rows_lost, 150u);
  EXPECT_EQ(writer.counters().write_errors, 2u);

  // Room for a row and a half: the whole row stays, the half is cut off again.
  EXPECT_EQ(fs::file_size(path()), header) << "nothing past the header";
  limit.set(header + 70);
  push_records(ring_, 150, 10);  // rows of 47 bytes: "0.150000,150,0.000,0.000,1,none,0,0.15,0,0,0,0\n"
  EXPECT_EQ(writer.drain(ring_), 10u);
  EXPECT_EQ(writer.counters().rows_written, 1u);
  EXPECT_EQ(writer.counters().rows_lost, 150u + 9u);
  EXPECT_EQ(writer.counters().write_errors, 3u);
  EXPECT_EQ(fs::file_size(path()), writer.counters().bytes_written) << "no partial row left at the end";

  limit.lift();
  push_records(ring_, 160, 5);
  EXPECT_EQ(writer.drain(ring_), 5u);
  writer.sync();
  EXPECT_EQ(writer.counters().records, 165u);
  EXPECT_EQ(writer.counters().rows_written, 6u);
  EXPECT_EQ(writer.counters().rows_lost, 159u);
  EXPECT_EQ(writer.counters().write_errors, 3u) << "none once there is room again";
  EXPECT_EQ(writer.counters().fsyncs, 1u);
  EXPECT_EQ(fs::file_size(path()), writer.counters().bytes_written);
  EXPECT_EQ(cycles_in(path()), (std::vector<std::uint64_t>{150, 160, 161, 162, 163, 164}))
      << "whole rows, with the lost ones missing";
  for (const std::string& line : lines_of(read_file(path()))) {
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 11) << line;
  }
}

TEST_F(TelemetryFile, SyncIsCountedAndWithoutAPathRecordsAreOnlyCounted) {
  {
    TelemetryWriter writer(path(), {"j"});
    push_records(ring_, 0, 4);
    writer.drain(ring_);
    writer.sync();
    writer.sync();
    EXPECT_EQ(writer.counters().fsyncs, 2u);
    EXPECT_EQ(writer.counters().write_errors, 0u);
    EXPECT_EQ(writer.counters().last_error, "");
    EXPECT_EQ(writer.counters().rotated_to, fs::path());
  }
  EXPECT_EQ(cycles_in(path()), (std::vector<std::uint64_t>{0, 1, 2, 3}));
  TelemetryWriter counting({}, {"j"});
  push_records(ring_, 4, 7);
  EXPECT_EQ(counting.drain(ring_), 7u);
  counting.sync();
  EXPECT_EQ(counting.counters().records, 7u);
  EXPECT_EQ(counting.counters().rows_written, 0u);
  EXPECT_EQ(counting.counters().fsyncs, 0u);
  EXPECT_EQ(counting.counters().path, fs::path());
  EXPECT_EQ(entries_of(dir_), std::vector<std::string>{"telemetry.csv"});
}

}  // namespace
