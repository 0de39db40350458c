#include "servoloop/rt/control_loop.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"

namespace servoloop::rt {
namespace {

constexpr std::size_t kRxBatch = 64;         // frames drained per receive call
constexpr std::size_t kMaxRxCallsPerBus = 8;  // bounds the read phase under a frame flood
constexpr std::size_t kStatusEvery = 64;      // cycles between timing-summary refreshes

std::vector<JointLimits> limits_of(const std::vector<LoopJoint>& joints) {
  std::vector<JointLimits> out;
  out.reserve(joints.size());
  for (const auto& j : joints) out.push_back(j.limits);
  return out;
}

void check_bus_options(const std::vector<LoopBusOptions>& options, std::size_t bus_count) {
  if (bus_count > kMaxBuses) {
    throw ConfigError("ControlLoop: at most " + std::to_string(kMaxBuses) + " buses, got " +
                      std::to_string(bus_count));
  }
  if (options.size() > bus_count) {
    throw ConfigError("ControlLoop: options for " + std::to_string(options.size()) + " buses, but the loop has " +
                      std::to_string(bus_count));
  }
  for (std::size_t b = 0; b < options.size(); ++b) {
    if (options[b].sync_id > can::kMaxStandardId) {
      throw ConfigError("ControlLoop: bus " + std::to_string(b) + " sync_id " + std::to_string(options[b].sync_id) +
                        " is not a standard CAN id (0..2047; CANopen uses 128 = 0x080)");
    }
  }
}

double clamp_torque(double tau, double limit) noexcept {
  if (!std::isfinite(tau)) return 0.0;  // a broken controller output never reaches a motor
  return std::clamp(tau, -limit, limit);
}

}  // namespace

ControlLoop::ControlLoop(LoopParams params, std::vector<can::Bus*> buses, std::vector<LoopJoint> joints,
                         std::vector<ControllerGroup> groups, std::size_t telemetry_capacity)
    : params_(params),
      period_ns_(static_cast<std::int64_t>(std::llround(1e9 / params.rate_hz))),
      buses_(std::move(buses)),
      joints_(std::move(joints)),
      groups_(std::move(groups)),
      supervisor_(params.supervisor, limits_of(joints_)),
      telemetry_(telemetry_capacity) {
  if (!(params.rate_hz > 0.0)) throw Error("ControlLoop: rate_hz must be > 0");
  if (joints_.size() > kMaxJoints) throw Error("ControlLoop: at most " + std::to_string(kMaxJoints) + " joints");
  if (params_.telemetry_decimation == 0) params_.telemetry_decimation = 1;
  check_bus_options(params_.buses, buses_.size());
  if (params_.stop_cycles == 0) throw ConfigError("ControlLoop: stop_cycles must be >= 1 (cycles of disable frames)");
  params_.buses.resize(buses_.size());
  std::vector<bool> owned(joints_.size(), false);
  std::size_t largest_group = 0;
  for (const auto& g : groups_) {
    if (g.controller == nullptr || g.controller->size() != g.joints.size()) {
      throw Error("ControlLoop: controller size does not match its joint list");
    }
    for (std::size_t j : g.joints) {
      if (j >= joints_.size() || owned[j]) throw Error("ControlLoop: joint index invalid or in two groups");
      owned[j] = true;
    }
    largest_group = std::max(largest_group, g.joints.size());
  }
  std::size_t frames_per_bus = 0;
  for (const auto& j : joints_) {
    if (j.drive == nullptr || j.bus >= buses_.size()) throw Error("ControlLoop: joint without drive or bus");
    frames_per_bus += j.drive->max_frames_per_call();
  }
  rx_.resize(kRxBatch);
  tx_.assign(buses_.size(), std::vector<can::Frame>(frames_per_bus + 1));  // + a SYNC
  observations_.resize(joints_.size());
  group_states_.resize(largest_group);
  group_setpoints_.resize(largest_group);
  group_commands_.resize(largest_group);
  commands_.resize(joints_.size());
  const double dt_s = 1.0 / params_.rate_hz;
  shapers_.resize(joints_.size());
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].setpoint_limits) shapers_[i].emplace(*joints_[i].setpoint_limits, dt_s);
  }
  estimated_count_.assign(joints_.size(), 0);
  bus_status_.resize(buses_.size());
  bus_observations_.resize(buses_.size());
  for (std::size_t b = 0; b < buses_.size(); ++b) bus_status_[b].health = buses_[b]->health();
}

// Controllers restart, and shaped setpoints and estimators restart at rest where each joint is
// now, so a (re)armed joint moves towards its target from its measured position instead of jumping.
void ControlLoop::reset_controllers() noexcept {
  for (auto& g : groups_) g.controller->reset();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const drivers::Drive& d = *joints_[i].drive;
    if (shapers_[i]) shapers_[i]->reset(d.state().position_rad);
    if (joints_[i].estimator != nullptr) {
      joints_[i].estimator->reset(d.state().position_rad);
      estimated_count_[i] = d.feedback_count();
    }
  }
}

// Step 3: only a new measurement goes through an estimator, so a missed reply is not counted
// as the joint standing still.
void ControlLoop::estimate() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    JointEstimator* e = joints_[i].estimator;
    const drivers::Drive& d = *joints_[i].drive;
    if (e == nullptr || d.feedback_count() == estimated_count_[i]) continue;
    estimated_count_[i] = d.feedback_count();
    e->update(d.state().position_rad);
  }
}

// What joint's controller sees: the drive's state, with position and velocity from its
// estimator when it has one.
JointState ControlLoop::controller_state(std::size_t joint) const noexcept {
  JointState s = joints_[joint].drive->state();
  if (const JointEstimator* e = joints_[joint].estimator) {
    s.position_rad = e->position_rad();
    s.velocity_rad_s = e->velocity_rad_s();
  }
  return s;
}

// The client's position is the target; position, velocity and acceleration come from the filter
// (the torque feedforward is kept as sent).
void ControlLoop::shape_setpoints() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (!shapers_[i]) continue;
    Setpoint& sp = current_setpoints_.joints[i];
    const control::TrajectorySample s = shapers_[i]->update(sp.position_rad);
    sp.position_rad = s.position;
    sp.velocity_rad_s = s.velocity;
    sp.acceleration_rad_s2 = s.acceleration;
  }
}

void ControlLoop::arm() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    observations_[i].feedback_count = joints_[i].drive->feedback_count();
  }
  supervisor_.arm(observations_);
  reset_controllers();
  state_ = LoopState::kRunning;
}

void ControlLoop::read_feedback() noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    for (std::size_t call = 0; call < kMaxRxCallsPerBus; ++call) {
      const std::size_t n = buses_[b]->receive(rx_);
      for (std::size_t k = 0; k < n; ++k) {
        bool routed = false;
        for (auto& j : joints_) {
          if (j.bus != b) continue;
          const drivers::FrameResult r = j.drive->handle(rx_[k]);
          if (r == drivers::FrameResult::kNotMine) continue;
          routed = true;
          if (r == drivers::FrameResult::kMalformed) ++rx_malformed_;
          break;
        }
        if (!routed) ++rx_unrouted_;
      }
      rx_frames_ += n;
      if (n < rx_.size()) break;
    }
  }
}

// A restart or reopen since the last look means the drives on that bus may have dropped out of
// their enabled state (bus-off stops a node; a replugged adapter may power-cycle them).
void ControlLoop::observe_buses() noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    LoopBusStatus& s = bus_status_[b];
    const can::BusHealth h = buses_[b]->health();
    if (h.restart_count != s.health.restart_count || h.reopen_count != s.health.reopen_count) {
      s.reinit_pending = true;
    }
    s.health = h;
    bus_observations_[b] = {h.state, s.refused_cycles, h.down_errno};
  }
}

void ControlLoop::supervise(bool overran) noexcept {
  const bool armed = state_ == LoopState::kRunning || state_ == LoopState::kFault;
  if (armed) supervisor_.check_buses(cycle_, bus_observations_);
  if (reset_requested_.exchange(false, std::memory_order_acq_rel) && supervisor_.faulted()) {
    if (supervisor_.reset()) {
      reset_controllers();
      state_ = LoopState::kRunning;
    }
  }
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const drivers::Drive& d = *joints_[i].drive;
    observations_[i] = {d.feedback_count(), d.state().position_rad, d.state().velocity_rad_s,
                        d.state().error_code};
  }
  if (armed && !supervisor_.check(cycle_, observations_, overran)) state_ = LoopState::kFault;
}

void ControlLoop::compute_commands() noexcept {
  current_setpoints_ = setpoints_.load();
  for (auto& c : commands_) c = JointCommand{};  // zero torque unless running
  if (state_ != LoopState::kRunning) return;
  shape_setpoints();
  for (auto& g : groups_) {
    const std::size_t n = g.joints.size();
    for (std::size_t k = 0; k < n; ++k) {
      group_states_[k] = controller_state(g.joints[k]);
      group_setpoints_[k] = current_setpoints_.joints[g.joints[k]];
    }
    g.controller->update({group_states_.data(), n}, {group_setpoints_.data(), n},
                         {group_commands_.data(), n});
    for (std::size_t k = 0; k < n; ++k) commands_[g.joints[k]] = group_commands_[k];
  }
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    commands_[i].torque_nm = clamp_torque(commands_[i].torque_nm, joints_[i].torque_limit_nm);
  }
}

void ControlLoop::write_commands() noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) write_bus(b);
}

// One batch per bus: every drive's frames, then the SYNC. What the bus refuses is dropped and
// counted, never kept: the next cycle encodes fresh commands from the latest setpoints.
void ControlLoop::write_bus(std::size_t b) noexcept {
  LoopBusStatus& s = bus_status_[b];
  const bool enable = s.reinit_pending && state_ == LoopState::kRunning;
  const bool disable = state_ == LoopState::kStopping;
  const std::span<can::Frame> frames(tx_[b]);
  std::size_t n = 0;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].bus != b) continue;
    drivers::Drive& d = *joints_[i].drive;
    if (disable) {
      n += d.encode_disable(frames.subspan(n));
    } else {
      n += enable ? d.encode_enable(frames.subspan(n)) : d.encode_command(commands_[i], frames.subspan(n));
    }
  }
  const LoopBusOptions& o = params_.buses[b];
  if (o.send_sync) drivers::canopen::encode_sync(frames[n++], o.sync_id);
  const std::size_t sent = buses_[b]->send_batch(frames.first(n));
  tx_frames_ += sent;
  tx_failed_ += n - sent;
  if (sent == n) {
    s.refused_cycles = 0;
    if (o.send_sync) ++s.sync_frames;
    if (enable) {
      s.reinit_pending = false;
      ++s.reinits;
    }
    return;
  }
  s.tx_dropped += n - sent;
  // A bus that is down is its own fault (kBusDown); only a bus that is there refuses sends.
  if (buses_[b]->health().state != can::BusState::kDown) ++s.refused_cycles;
}

void ControlLoop::publish(std::int64_t deadline_ns, std::int64_t wake_ns, std::int64_t compute_ns) noexcept {
  TelemetryRecord& rec = status_scratch_.last;
  rec.cycle = cycle_;
  rec.t_ns = deadline_ns;
  rec.wake_latency_ns = static_cast<std::int32_t>(std::clamp<std::int64_t>(wake_ns - deadline_ns, INT32_MIN, INT32_MAX));
  rec.compute_ns = static_cast<std::int32_t>(std::min<std::int64_t>(compute_ns, INT32_MAX));
  rec.state = state_;
  rec.fault = static_cast<std::uint8_t>(supervisor_.fault().reason);
  rec.joint_count = static_cast<std::uint16_t>(joints_.size());
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const JointState& s = joints_[i].drive->state();
    rec.joints[i] = {current_setpoints_.joints[i].position_rad, s.position_rad, s.velocity_rad_s,
                     s.torque_nm, commands_[i].torque_nm, supervisor_.feedback_age(i)};
  }
  if (cycle_ % params_.telemetry_decimation == 0) telemetry_.push(rec);

  status_scratch_.fault = supervisor_.fault();
  status_scratch_.overruns = overruns_;
  status_scratch_.missed_replies = supervisor_.missed_replies();
  status_scratch_.rx_frames = rx_frames_;
  status_scratch_.rx_unrouted = rx_unrouted_;
  status_scratch_.rx_malformed = rx_malformed_;
  status_scratch_.tx_frames = tx_frames_;
  status_scratch_.tx_failed = tx_failed_;
  status_scratch_.telemetry_dropped = telemetry_.dropped();
  status_scratch_.bus_count = static_cast<std::uint8_t>(buses_.size());
  std::copy(bus_status_.begin(), bus_status_.end(), status_scratch_.buses.begin());
  if (cycle_ % kStatusEvery == 0) {
    status_scratch_.wake_latency = DurationSummary::of(wake_stats_);
    status_scratch_.compute = DurationSummary::of(compute_stats_);
  }
  status_.store(status_scratch_);
}

// The stop sequence replaces supervision and control: whatever the state, from this cycle on
// each drive gets its disable frames (the protocol's own sequence, e.g. MIT zero torque then
// exit motor mode; CiA 402 disable operation then the SYNC that latches it).
void ControlLoop::enter_stop() noexcept {
  if (state_ == LoopState::kStopping || state_ == LoopState::kStopped) return;
  state_ = LoopState::kStopping;
  stop_cycles_left_ = params_.stop_cycles;
}

void ControlLoop::cycle(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept {
  const bool overran = wake_ns - deadline_ns > period_ns_;
  if (overran) ++overruns_;
  if (stop_requested_.load(std::memory_order_acquire)) enter_stop();
  read_feedback();
  observe_buses();
  const bool stopping = state_ == LoopState::kStopping;
  if (!stopping && state_ != LoopState::kStopped) {
    supervise(overran);
    estimate();
    compute_commands();
  }
  if (state_ != LoopState::kStopped) write_commands();
  if (stopping && --stop_cycles_left_ == 0) state_ = LoopState::kStopped;
  const std::int64_t compute_ns = monotonic_ns() - wake_ns;
  wake_stats_.add(wake_ns - deadline_ns);
  compute_stats_.add(compute_ns);
  publish(deadline_ns, wake_ns, compute_ns);
  ++cycle_;
}

void ControlLoop::run(const std::atomic<bool>& stop) noexcept {
  // Deadlines are t0 + k T on an absolute timeline: lateness never accumulates into drift.
  std::int64_t deadline = (monotonic_ns() / period_ns_ + 1) * period_ns_;
  while (state_ != LoopState::kStopped) {
    if (stop.load(std::memory_order_acquire)) request_stop();
    sleep_until_ns(deadline);
    cycle(deadline, monotonic_ns());
    deadline += period_ns_;
    // After a stall longer than a period, skip the deadlines already missed instead of
    // running a burst of back-to-back cycles (counted as overruns in cycle()).
    const std::int64_t now = monotonic_ns();
    if (now > deadline + period_ns_) deadline += ((now - deadline) / period_ns_) * period_ns_;
  }
}

}  // namespace servoloop::rt
