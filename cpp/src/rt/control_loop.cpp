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
    if (options[b].heartbeat_cycles > 0 && (options[b].heartbeat_node_id < 1 || options[b].heartbeat_node_id > 127)) {
      throw ConfigError("ControlLoop: bus " + std::to_string(b) + " heartbeat node id " +
                        std::to_string(options[b].heartbeat_node_id) + " is not a CANopen node id (1..127)");
    }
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
  if (params_.recovery_cycles == 0 || params_.enable_round_cycles == 0) {
    throw ConfigError("ControlLoop: recovery_cycles and enable_round_cycles must be >= 1");
  }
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
  tx_.assign(buses_.size(), std::vector<can::Frame>(frames_per_bus + 2));  // + a SYNC and a heartbeat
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
  const std::size_t n = joints_.size();
  outputs_.assign(n, Output::kCommand);
  foreign_.assign(n, 0);
  reaction_cycles_.assign(n, 0);
  rest_count_.assign(n, 0);
  disabled_.assign(n, false);
  needs_enable_.assign(n, false);
  reacting_.assign(n, false);
  hold_position_.assign(n, 0.0);
  integrated_position_.assign(n, 0.0);
  recovery_count_.assign(n, 0);
  bus_status_.resize(buses_.size());
  wire_windows_.resize(buses_.size());
  wire_window_cycles_ = static_cast<std::uint64_t>(std::max<long long>(1, std::llround(params_.rate_hz)));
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
    integrated_position_[i] = d.state().position_rad;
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

// A velocity-mode joint without a shaper follows the client's velocity; the position it is
// supervised against moves with it (the client's position is not used).
void ControlLoop::integrate_velocity_setpoints() noexcept {
  const double dt_s = 1.0 / params_.rate_hz;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].mode != CommandMode::kVelocity || shapers_[i]) continue;
    Setpoint& sp = current_setpoints_.joints[i];
    if (std::isfinite(sp.velocity_rad_s)) integrated_position_[i] += sp.velocity_rad_s * dt_s;
    sp.position_rad = integrated_position_[i];
    sp.acceleration_rad_s2 = 0.0;
  }
}

JointCommand ControlLoop::resting_command(std::size_t i) const noexcept {
  return drivers::resting_command(*joints_[i].drive);
}

void ControlLoop::arm() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    observations_[i].feedback_count = joints_[i].drive->feedback_count();
    observations_[i].foreign_count = foreign_[i];
  }
  supervisor_.arm(observations_);
  reset_controllers();
  state_ = LoopState::kRunning;
}

// --- fault reaction ------------------------------------------------------------------------

void ControlLoop::enter_fault() noexcept {
  state_ = LoopState::kFault;
  start_reactions();
}

void ControlLoop::start_reactions() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    reaction_cycles_[i] = 0;
    rest_count_[i] = 0;
    hold_position_[i] = joints_[i].drive->command_mode() == CommandMode::kPosition
                            ? joints_[i].drive->state().position_rad
                            : controller_state(i).position_rad;
  }
}

// Each joint's reaction for this cycle, then whether it is done: at rest on fresh feedback for
// rest_cycles samples in a row, or disable_cycles after the fault, its drive is disabled (and
// stays so, one disable batch per cycle, until a reset re-enables it).
// Joint i's reaction frames for this cycle (commands_[i], outputs_[i]), nothing else.
void ControlLoop::reaction_output(std::size_t i) noexcept {
  using drivers::FaultReaction;
  JointCommand& c = commands_[i];
  c = resting_command(i);
  outputs_[i] = Output::kCommand;
  const LoopJoint& j = joints_[i];
  const JointReaction& r = j.reaction;
  const bool follows_target = j.drive->command_mode() != CommandMode::kTorque;
  // A velocity older than a few cycles is no ground for a torque: it would keep pushing.
  const bool fresh = supervisor_.feedback_age(i) <= 2;
  switch (r.kind) {
    case FaultReaction::kDisable: outputs_[i] = Output::kDisable; break;
    case FaultReaction::kZeroTorque:
      // A drive following a target cannot be told zero torque (the config refuses it): it coasts disabled.
      if (follows_target) outputs_[i] = Output::kDisable;
      break;
    case FaultReaction::kQuickStop: outputs_[i] = Output::kQuickStop; break;
    case FaultReaction::kHold:
      if (j.drive->command_mode() == CommandMode::kVelocity) break;  // refused by the config: it stands
      c.position_rad = hold_position_[i];
      c.kp_nm_per_rad = r.hold_kp_nm_per_rad;
      c.kd_nm_s_per_rad = r.hold_kd_nm_s_per_rad;
      break;
    case FaultReaction::kDamp:
      if (follows_target) {
        // The resting command: the drive's own velocity loop brakes the joint to a stand.
      } else if (j.drive->drive_side_gains()) {
        c.kd_nm_s_per_rad = r.damping_nm_s_per_rad;
      } else if (fresh) {
        c.torque_nm = clamp_torque(-r.damping_nm_s_per_rad * controller_state(i).velocity_rad_s, j.torque_limit_nm);
      } else {
        outputs_[i] = Output::kQuickStop;  // encode_output falls back to zero torque without one
      }
      break;
  }
}

void ControlLoop::react() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (disabled_[i]) {
      commands_[i] = JointCommand{};
      outputs_[i] = Output::kDisable;
      continue;
    }
    reaction_output(i);
    const JointReaction& r = joints_[i].reaction;
    const JointState s = controller_state(i);
    if (supervisor_.feedback_age(i) == 0) {
      rest_count_[i] = std::fabs(s.velocity_rad_s) <= r.rest_velocity_rad_s ? rest_count_[i] + 1 : 0;
    }
    ++reaction_cycles_[i];
    if (r.kind == drivers::FaultReaction::kDisable || reaction_cycles_[i] >= r.disable_cycles ||
        rest_count_[i] >= r.rest_cycles) {
      disabled_[i] = true;
    }
  }
}

// --- recovery ------------------------------------------------------------------------------

// The drive can take commands: ready, not reporting itself disabled or faulted.
bool ControlLoop::drive_up(std::size_t i) const noexcept {
  const drivers::Drive& d = *joints_[i].drive;
  const drivers::PowerState p = d.power_state();
  return d.ready() && p != drivers::PowerState::kDisabled && p != drivers::PowerState::kFault;
}

void ControlLoop::begin_recovery() noexcept {
  state_ = LoopState::kRecovering;
  recovery_cycle_ = 0;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    needs_enable_[i] = disabled_[i] || !drive_up(i) || bus_status_[joints_[i].bus].reinit_pending;
    reacting_[i] = !needs_enable_[i];
    recovery_count_[i] = joints_[i].drive->feedback_count();
  }
}

// The drives that need it get their enable frames, one round every enable_round_cycles (zero
// torque in between); drives still enabled keep their fault reaction; done when every drive is
// up with feedback newer than the reset and the supervisor clears. Out of time, the fault stays and every drive is disabled again.
void ControlLoop::recover() noexcept {
  bool done = recovery_cycle_ > 0;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    commands_[i] = resting_command(i);
    const bool round = recovery_cycle_ % params_.enable_round_cycles == 0;
    outputs_[i] = needs_enable_[i] && round ? Output::kEnable : Output::kCommand;
    // A drive still enabled keeps braking (or holding) as its reaction says, not zero torque.
    if (reacting_[i]) reaction_output(i);
    if (needs_enable_[i] && recovery_cycle_ > 0 && drive_up(i)) needs_enable_[i] = false;
    done = done && drive_up(i) && joints_[i].drive->feedback_count() != recovery_count_[i];
  }
  ++recovery_cycle_;
  if (done && supervisor_.reset()) {
    for (std::size_t i = 0; i < joints_.size(); ++i) {
      disabled_[i] = false;
      needs_enable_[i] = false;
      observations_[i].feedback_count = joints_[i].drive->feedback_count();
      observations_[i].foreign_count = foreign_[i];
    }
    for (LoopBusStatus& b : bus_status_) {
      if (!b.reinit_pending) continue;
      b.reinit_pending = false;
      ++b.reinits;
    }
    supervisor_.arm(observations_);
    reset_controllers();
    hold_where_joints_are();
    ++recoveries_;
    state_ = LoopState::kRunning;
    return;
  }
  if (recovery_cycle_ >= params_.recovery_cycles) {
    for (std::size_t i = 0; i < joints_.size(); ++i) disabled_[i] = true;
    ++recovery_failures_;
    state_ = LoopState::kFault;
  }
}

// The setpoints become the measured positions until a client stores new ones (Seqlock version).
void ControlLoop::hold_where_joints_are() noexcept {
  hold_table_ = setpoints_.load();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    hold_table_.joints[i] = Setpoint{};
    hold_table_.joints[i].position_rad = controller_state(i).position_rad;
    integrated_position_[i] = hold_table_.joints[i].position_rad;
  }
  hold_version_ = setpoints_.version();
  holding_ = true;
}

void ControlLoop::read_feedback() noexcept {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    for (std::size_t call = 0; call < kMaxRxCallsPerBus; ++call) {
      const std::size_t n = buses_[b]->receive(rx_);
      for (std::size_t k = 0; k < n; ++k) {
        count_wire(b, rx_[k]);
        bool routed = false;
        for (auto& j : joints_) {
          if (j.bus != b) continue;
          const drivers::FrameResult r = j.drive->handle(rx_[k]);
          if (r == drivers::FrameResult::kNotMine) continue;
          routed = true;
          if (r == drivers::FrameResult::kMalformed) ++rx_malformed_;
          if (r == drivers::FrameResult::kForeign) ++foreign_[static_cast<std::size_t>(&j - joints_.data())];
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
  const bool armed =
      state_ == LoopState::kRunning || state_ == LoopState::kFault || state_ == LoopState::kRecovering;
  if (armed) supervisor_.check_buses(cycle_, bus_observations_);
  if (reset_requested_.exchange(false, std::memory_order_acq_rel) && state_ == LoopState::kFault) begin_recovery();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const drivers::Drive& d = *joints_[i].drive;
    const JointState& s = d.state();
    observations_[i] = {d.feedback_count(), s.position_rad, s.velocity_rad_s, s.error_code,
                        current_setpoints_.joints[i].position_rad, d.power_state(), foreign_[i], s.temperature_c};
  }
  if (armed && !supervisor_.check(cycle_, observations_, overran) && state_ == LoopState::kRunning) enter_fault();
}

void ControlLoop::compute_commands() noexcept {
  if (state_ == LoopState::kFault) return react();
  if (state_ == LoopState::kRecovering) return recover();
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    commands_[i] = resting_command(i);  // nothing asked unless running
    outputs_[i] = Output::kCommand;
  }
  if (state_ != LoopState::kRunning) return;
  if (holding_ && setpoints_.version() == hold_version_) {
    current_setpoints_ = hold_table_;
  } else {
    holding_ = false;
    current_setpoints_ = setpoints_.load();
  }
  shape_setpoints();
  integrate_velocity_setpoints();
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

// A joint's frames for this cycle: what outputs_ says, the stop sequence overriding it.
std::size_t ControlLoop::encode_output(std::size_t i, std::span<can::Frame> out) noexcept {
  drivers::Drive& d = *joints_[i].drive;
  switch (outputs_[i]) {
    case Output::kEnable: return d.encode_enable(out);
    case Output::kDisable: return d.encode_disable(out);
    case Output::kQuickStop:
      if (const std::size_t n = d.encode_quick_stop(out); n > 0) return n;
      return d.encode_command(resting_command(i), out);  // a drive without one gets the resting command
    case Output::kCommand: break;
  }
  return d.encode_command(commands_[i], out);
}

// One batch per bus: every drive's frames, then the SYNC, then the heartbeat when due. What the
// bus refuses is dropped and counted, never kept: the next cycle encodes fresh commands from the
// latest setpoints.
void ControlLoop::write_bus(std::size_t b) noexcept {
  LoopBusStatus& s = bus_status_[b];
  const bool enable = s.reinit_pending && state_ == LoopState::kRunning;
  const std::span<can::Frame> frames(tx_[b]);
  std::size_t n = 0;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].bus != b) continue;
    if (enable) outputs_[i] = Output::kEnable;
    n += encode_output(i, frames.subspan(n));
  }
  const LoopBusOptions& o = params_.buses[b];
  if (o.send_sync) drivers::canopen::encode_sync(frames[n++], o.sync_id);
  if (o.heartbeat_cycles > 0 && cycle_ % o.heartbeat_cycles == 0) {
    drivers::canopen::encode_heartbeat(o.heartbeat_node_id, drivers::canopen::NmtState::kOperational, frames[n++]);
  }
  const std::size_t sent = buses_[b]->send_batch(frames.first(n));
  for (std::size_t k = 0; k < sent; ++k) count_wire(b, frames[k]);
  tx_frames_ += sent;
  tx_failed_ += n - sent;
  if (state_ == LoopState::kStopping) stop_frames_refused_ += n - sent;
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

void ControlLoop::count_wire(std::size_t b, const can::Frame& frame) noexcept {
  const can::FrameBits bits = can::frame_bits(frame);
  WireWindow& w = wire_windows_[b];
  w.bits += static_cast<std::uint64_t>(bits.nominal + bits.data);
  w.busy_ns += can::frame_time_ns(bits, params_.buses[b].rates);
  bus_status_[b].wire_bits += static_cast<std::uint64_t>(bits.nominal + bits.data);
}

// Every second of cycles, each bus's measured load becomes the one published.
void ControlLoop::roll_wire_windows() noexcept {
  if (cycle_ == 0 || cycle_ % wire_window_cycles_ != 0 || cycle_ == wire_rolled_cycle_) return;
  wire_rolled_cycle_ = cycle_;
  const double span_ns = static_cast<double>(wire_window_cycles_) * static_cast<double>(period_ns_);
  for (std::size_t b = 0; b < wire_windows_.size(); ++b) {
    WireWindow& w = wire_windows_[b];
    bus_status_[b].load_percent = 100.0 * static_cast<double>(w.busy_ns) / span_ns;
    bus_status_[b].bits_per_s = static_cast<double>(w.bits) / (span_ns * 1e-9);
    w = WireWindow{};
  }
}

void ControlLoop::publish(std::int64_t deadline_ns, std::int64_t wake_ns, std::int64_t compute_ns) noexcept {
  roll_wire_windows();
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
  rec.bus_count = static_cast<std::uint8_t>(buses_.size());
  for (std::size_t b = 0; b < buses_.size(); ++b) rec.bus_load_percent[b] = static_cast<float>(bus_status_[b].load_percent);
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
  status_scratch_.recoveries = recoveries_;
  status_scratch_.recovery_failures = recovery_failures_;
  status_scratch_.stop_frames_refused = stop_frames_refused_;
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const drivers::Drive& d = *joints_[i].drive;
    status_scratch_.joints[i] = {d.power_state(), d.ready(), disabled_[i], foreign_[i]};
  }
  status_scratch_.bus_count = static_cast<std::uint8_t>(buses_.size());
  std::copy(bus_status_.begin(), bus_status_.end(), status_scratch_.buses.begin());
  if (cycle_ % kStatusEvery == 0) {
    status_scratch_.wake_latency = DurationSummary::of(wake_stats_);
    status_scratch_.compute = DurationSummary::of(compute_stats_);
  }
  status_.store(status_scratch_);
}

// The stop sequence replaces control: a joint that was running (or still reacting to a fault)
// is brought to rest by its fault reaction from this cycle on, and disabled once at rest or after
// its disable_cycles; a joint that was not gets its disable frames at once (the protocol's own
// sequence, e.g. MIT zero torque then exit motor mode; CiA 402 disable operation then the SYNC
// that latches it). The stop ends after stop_cycles cycles in which every drive got them.
void ControlLoop::enter_stop() noexcept {
  if (state_ == LoopState::kStopping || state_ == LoopState::kStopped) return;
  if (state_ == LoopState::kRunning) {
    start_reactions();
  } else if (state_ != LoopState::kFault) {
    for (std::size_t i = 0; i < joints_.size(); ++i) disabled_[i] = true;
  }
  state_ = LoopState::kStopping;
  stop_cycles_left_ = params_.stop_cycles;
}

// While stopping the supervisor only keeps each joint's feedback age (the reactions' rest test);
// nothing latches any more.
void ControlLoop::stop_step() noexcept {
  for (std::size_t i = 0; i < joints_.size(); ++i) observations_[i].feedback_count = joints_[i].drive->feedback_count();
  supervisor_.track(observations_);
  estimate();
  react();
}

void ControlLoop::cycle(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept {
  const bool overran = wake_ns - deadline_ns > period_ns_;
  if (overran) ++overruns_;
  if (stop_requested_.load(std::memory_order_acquire)) enter_stop();
  read_feedback();
  observe_buses();
  const bool stopping = state_ == LoopState::kStopping;
  if (stopping) {
    stop_step();
  } else if (state_ != LoopState::kStopped) {
    supervise(overran);
    estimate();
    compute_commands();
  }
  if (state_ != LoopState::kStopped) write_commands();
  const bool all_disabling = std::all_of(outputs_.begin(), outputs_.end(), [](Output o) { return o == Output::kDisable; });
  if (stopping && all_disabling && --stop_cycles_left_ == 0) state_ = LoopState::kStopped;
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
