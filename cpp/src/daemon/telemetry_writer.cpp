#include "servoloop/daemon/telemetry_writer.hpp"

#include <fcntl.h>
#include <stdio.h>  // renameat2, RENAME_NOREPLACE
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstring>
#include <ctime>
#include <string_view>

#include "servoloop/core/error.hpp"
#include "servoloop/rt/supervisor.hpp"

namespace servoloop::daemon {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kWriteBytes = 64 * 1024;  // rows buffered before a write
constexpr std::size_t kFieldBytes = 256;        // longer than any formatted field of a row
constexpr int kMaxRotatedNames = 1000;          // <stem>.<time>-1 .. -999 before giving up
constexpr const char* kJointColumns[] = {"setpoint", "position", "velocity", "torque", "command", "feedback_age"};

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

// What stands at the CSV path when it is not a regular file, and what is (not) done with it.
std::string refusal(mode_t mode) {
  if (S_ISLNK(mode)) return "a symbolic link; not following it";
  const char* what = S_ISDIR(mode)    ? "a directory"
                     : S_ISFIFO(mode) ? "a FIFO"
                     : S_ISSOCK(mode) ? "a socket"
                     : S_ISCHR(mode)  ? "a character device"
                     : S_ISBLK(mode)  ? "a block device"
                                      : "not a regular file";
  return std::string(what) + "; not writing to it";
}

// Beside the file: <stem>.<its mtime, UTC>[-n]<ext>, e.g. telemetry.20261218T131502Z-1.csv.
fs::path rotated_name(const fs::path& path, std::time_t mtime, int n) {
  std::tm tm{};
  ::gmtime_r(&mtime, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%dT%H%M%SZ", &tm);
  std::string name = path.stem().string() + "." + stamp;
  if (n > 0) name.append("-").append(std::to_string(n));
  return path.parent_path() / (name + path.extension().string());
}

// rename(2) that fails with EEXIST rather than replace `to`; 0 or the errno. Filesystems without
// RENAME_NOREPLACE (NFS) get link(2) + unlink(2), which cannot replace anything either.
int rename_no_replace(const fs::path& from, const fs::path& to) {
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS) return errno;
  if (::link(from.c_str(), to.c_str()) != 0) return errno;
  return ::unlink(from.c_str()) == 0 ? 0 : errno;
}

// Moves the regular file at `path` to the first free rotated name; returns that name.
fs::path move_aside(const fs::path& path, const struct stat& st) {
  for (int n = 0; n < kMaxRotatedNames; ++n) {
    const fs::path to = rotated_name(path, st.st_mtim.tv_sec, n);
    const int err = rename_no_replace(path, to);
    if (err == 0) return to;
    if (err != EEXIST) {
      throw Error("telemetry: cannot rename the previous " + quoted(path) + " to " + quoted(to) + ": " +
                  std::strerror(err));
    }
  }
  throw Error("telemetry: cannot rename the previous " + quoted(path) + " aside: " +
              quoted(rotated_name(path, st.st_mtim.tv_sec, 0)) + " and its " +
              std::to_string(kMaxRotatedNames - 1) + " numbered variants are taken");
}

// pwrite(2) of all of `data` at `offset`, up to the first error (err); returns the bytes written.
std::size_t write_at(int fd, std::string_view data, std::uint64_t offset, int& err) {
  std::size_t done = 0;
  err = 0;
  while (done < data.size()) {
    const ssize_t n = ::pwrite(fd, data.data() + done, data.size() - done, static_cast<off_t>(offset + done));
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    err = n < 0 ? errno : EIO;  // 0 bytes of a non-empty write: no progress to wait for
    break;
  }
  return done;
}

[[gnu::format(printf, 2, 3)]] void appendf(std::string& out, const char* format, ...) {
  char field[kFieldBytes];
  va_list args;
  va_start(args, format);
  const int n = std::vsnprintf(field, sizeof(field), format, args);
  va_end(args);
  if (n > 0) out.append(field, std::min(static_cast<std::size_t>(n), sizeof(field) - 1));
}

}  // namespace

TelemetryWriter::TelemetryWriter(const fs::path& path, std::vector<std::string> joint_names,
                                 std::vector<std::string> bus_names)
    : names_(std::move(joint_names)), bus_names_(std::move(bus_names)) {
  counters_.path = path;
  if (path.empty()) return;
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode)) {
      throw Error("telemetry: " + quoted(path) + " is " + refusal(st.st_mode) +
                  " (telemetry.csv / --csv must name a regular file, which is renamed aside, or nothing)");
    }
    counters_.rotated_to = move_aside(path, st);
  } else if (errno != ENOENT) {
    throw Error("telemetry: cannot inspect " + quoted(path) + ": " + std::strerror(errno));
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0640);
  if (fd_ < 0) throw Error("telemetry: cannot create " + quoted(path) + ": " + std::strerror(errno));
  std::string header = "t_s,cycle,wake_latency_us,compute_us,state,fault";
  for (const auto& n : names_) {
    for (const char* column : kJointColumns) header += "," + n + "." + column;
  }
  for (const auto& b : bus_names_) {
    header += ',';
    header += b;
    header += ".load_percent";
  }
  header += '\n';
  int err = 0;
  counters_.bytes_written = write_at(fd_, header, 0, err);
  if (err != 0) {
    ::close(fd_);
    throw Error("telemetry: cannot write the header of " + quoted(path) + ": " + std::strerror(err));
  }
  buffer_.reserve(2 * kWriteBytes);
}

TelemetryWriter::~TelemetryWriter() {
  if (fd_ < 0) return;
  flush();
  ::close(fd_);
}

void TelemetryWriter::append_row(const rt::TelemetryRecord& r) {
  if (t0_ns_ < 0) t0_ns_ = r.t_ns;
  // The fault by its status name ("none", "feedback_timeout", ...).
  const std::string_view fault = rt::to_string(static_cast<rt::FaultReason>(r.fault));
  appendf(buffer_, "%.6f,%llu,%.3f,%.3f,%u,%.*s", 1e-9 * static_cast<double>(r.t_ns - t0_ns_),
          static_cast<unsigned long long>(r.cycle), 1e-3 * r.wake_latency_ns, 1e-3 * r.compute_ns,
          static_cast<unsigned>(r.state), static_cast<int>(fault.size()), fault.data());
  for (std::size_t i = 0; i < names_.size() && i < r.joint_count; ++i) {
    const rt::JointSample& j = r.joints[i];
    appendf(buffer_, ",%.9g,%.9g,%.9g,%.9g,%.9g,%u", j.setpoint_rad, j.position_rad, j.velocity_rad_s, j.torque_nm,
            j.command_nm, j.feedback_age);
  }
  for (std::size_t b = 0; b < bus_names_.size(); ++b) {
    appendf(buffer_, ",%.3f", b < r.bus_count ? static_cast<double>(r.bus_load_percent[b]) : 0.0);
  }
  buffer_ += '\n';
}

std::size_t TelemetryWriter::drain(SpscRing<rt::TelemetryRecord>& ring) {
  rt::TelemetryRecord r;
  std::size_t n = 0;
  while (ring.pop(r)) {
    ++n;
    if (on_record_) on_record_(r);
    if (fd_ < 0) continue;
    append_row(r);
    if (buffer_.size() >= kWriteBytes) flush();
  }
  counters_.records += n;
  flush();  // one write per drain: a killed daemon leaves every drained row in the file
  return n;
}

void TelemetryWriter::flush() {
  if (buffer_.empty()) return;
  int err = 0;
  const std::size_t done = write_at(fd_, buffer_, counters_.bytes_written, err);
  // Whole rows only: the start of a row cut off by the error is dropped from the file again
  // (the next write starts where it began), so the file stays a CSV with rows missing.
  const std::size_t kept = done == 0 ? 0 : buffer_.rfind('\n', done - 1) + 1;
  auto rows_in = [](std::string_view s) { return static_cast<std::uint64_t>(std::count(s.begin(), s.end(), '\n')); };
  const std::uint64_t rows = rows_in(buffer_);
  const std::uint64_t lost = rows_in(std::string_view(buffer_).substr(kept));
  if (err != 0) {
    note_error("write", err);
    if (kept < done && ::ftruncate(fd_, static_cast<off_t>(counters_.bytes_written + kept)) != 0) {
      note_error("ftruncate", errno);
    }
  }
  counters_.rows_written += rows - lost;
  counters_.rows_lost += lost;
  counters_.bytes_written += kept;
  buffer_.clear();
}

void TelemetryWriter::sync() {
  if (fd_ < 0) return;
  flush();
  if (::fsync(fd_) == 0) {
    ++counters_.fsyncs;
  } else {
    note_error("fsync", errno);
  }
}

void TelemetryWriter::note_error(const char* call, int err) {
  ++counters_.write_errors;
  counters_.last_error = std::string(call) + ": " + std::strerror(err);
}

}  // namespace servoloop::daemon
