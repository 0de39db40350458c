#include "servoloop/can/bus_reopener.hpp"

#include <algorithm>
#include <cmath>

#include "servoloop/core/error.hpp"

namespace servoloop::can {

std::string_view to_string(ReopenOutcome o) noexcept {
  switch (o) {
    case ReopenOutcome::kHealthy: return "healthy";
    case ReopenOutcome::kWaiting: return "waiting";
    case ReopenOutcome::kReopened: return "reopened";
    case ReopenOutcome::kFailed: return "failed";
  }
  return "unknown";
}

BusReopener::BusReopener(Bus& bus, BackoffParams params)
    : bus_(bus), params_(params), delay_ns_(params.initial_ns) {
  if (params_.initial_ns <= 0 || params_.max_ns < params_.initial_ns || !(params_.factor >= 1.0)) {
    throw ConfigError("BusReopener: backoff needs initial_ns > 0, max_ns >= initial_ns and factor >= 1 (got " +
                      std::to_string(params_.initial_ns) + ", " + std::to_string(params_.max_ns) + ", " +
                      std::to_string(params_.factor) + ")");
  }
}

ReopenOutcome BusReopener::poll(std::int64_t now_ns) {
  if (!bus_.needs_reopen()) return ReopenOutcome::kHealthy;
  if (failing_ && now_ns < next_ns_) return ReopenOutcome::kWaiting;
  ++attempts_;
  try {
    bus_.reopen();
  } catch (const Error& e) {
    if (failing_) {
      const double grown = static_cast<double>(delay_ns_) * params_.factor;
      delay_ns_ = static_cast<std::int64_t>(std::min(grown, static_cast<double>(params_.max_ns)));
    }
    failing_ = true;
    next_ns_ = now_ns + delay_ns_;
    last_failure_ = e.what();
    return ReopenOutcome::kFailed;
  }
  ++reopens_;
  failing_ = false;
  delay_ns_ = params_.initial_ns;
  last_failure_.clear();
  return ReopenOutcome::kReopened;
}

}  // namespace servoloop::can
