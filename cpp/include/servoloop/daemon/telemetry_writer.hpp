#pragma once
// Drains the loop's telemetry ring into a CSV file (buffered; outside the real-time thread).
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "servoloop/core/spsc_ring.hpp"
#include "servoloop/rt/telemetry.hpp"

namespace servoloop::daemon {

class TelemetryWriter {
 public:
  /// path empty: records are drained and counted but not written.
  TelemetryWriter(const std::filesystem::path& path, std::vector<std::string> joint_names);
  ~TelemetryWriter();
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;

  /// Pop every waiting record; returns how many were taken.
  std::size_t drain(SpscRing<rt::TelemetryRecord>& ring);
  void flush();
  std::uint64_t records() const noexcept { return records_; }

 private:
  void write_header();
  void write(const rt::TelemetryRecord& r);

  std::FILE* file_ = nullptr;
  std::vector<std::string> names_;
  std::uint64_t records_ = 0;
  std::int64_t t0_ns_ = -1;
};

}  // namespace servoloop::daemon
