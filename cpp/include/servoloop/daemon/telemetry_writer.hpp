#pragma once
// Drains the loop's telemetry ring into a CSV file (buffered; outside the real-time thread).
// The configured path always holds the newest run: a regular file already there is renamed aside
// first (never truncated, never overwritten); anything else there (a symlink, a directory, a
// device) is refused. Write errors are counted with the rows they cost, never hidden
// (docs/daemon.md "Telemetry").
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "servoloop/core/spsc_ring.hpp"
#include "servoloop/rt/telemetry.hpp"

namespace servoloop::daemon {

/// What the writer did with its file (status "telemetry").
struct TelemetryFileCounters {
  std::filesystem::path path;        ///< the CSV written; empty when records are only counted
  std::filesystem::path rotated_to;  ///< where the file found at `path` was renamed; empty when none
  std::uint64_t records = 0;         ///< taken from the ring
  std::uint64_t rows_written = 0;    ///< data rows in the file (the header not counted)
  std::uint64_t rows_lost = 0;       ///< rows a write error kept out of the file
  std::uint64_t bytes_written = 0;   ///< size of the file, header included [bytes]
  std::uint64_t write_errors = 0;    ///< failed pwrite(2), ftruncate(2) and fsync(2) calls
  std::string last_error;            ///< strerror text of the last of them ("" when none)
  std::uint64_t fsyncs = 0;          ///< successful fsync(2) calls
};

class TelemetryWriter {
 public:
  /// path empty: records are drained and counted but not written. Throws servoloop::Error when
  /// the path is not a regular file or nothing, or the file cannot be moved aside or created.
  /// Columns: time, cycle, timing, state, fault; per joint <name>.setpoint ... <name>.feedback_age;
  /// per bus <name>.load_percent (measured, rt::LoopBusStatus::load_percent).
  TelemetryWriter(const std::filesystem::path& path, std::vector<std::string> joint_names,
                  std::vector<std::string> bus_names = {});
  ~TelemetryWriter();
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;

  /// Pop every waiting record and write their rows out (one write(2) per 64 KiB and one at the
  /// end, no fsync); returns how many were taken. After a write error it keeps taking them.
  std::size_t drain(SpscRing<rt::TelemetryRecord>& ring);
  /// Write out what is buffered (no fsync).
  void flush();
  /// flush(), then fsync(2): on stop and on a fault, so that the record of it survives a crash.
  void sync();
  const TelemetryFileCounters& counters() const noexcept { return counters_; }
  /// Called with every record drain() takes, on the draining thread (the socket's subscribers);
  /// empty: none.
  void on_record(std::function<void(const rt::TelemetryRecord&)> f) { on_record_ = std::move(f); }

 private:
  void append_row(const rt::TelemetryRecord& r);
  void note_error(const char* call, int err);

  int fd_ = -1;
  std::string buffer_;  ///< whole rows, not yet written
  std::vector<std::string> names_;
  std::vector<std::string> bus_names_;
  std::int64_t t0_ns_ = -1;
  TelemetryFileCounters counters_;
  std::function<void(const rt::TelemetryRecord&)> on_record_;
};

}  // namespace servoloop::daemon
