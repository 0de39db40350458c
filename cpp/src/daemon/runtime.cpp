#include "servoloop/daemon/runtime.hpp"

#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>

#include "config_text.hpp"
#include "estimators.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/protocols.hpp"
#include "factories.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/bus_plan.hpp"
#include "servoloop/daemon/bus_link_check.hpp"

namespace servoloop::daemon {

namespace {

std::vector<can::Bus*> raw(const std::vector<std::unique_ptr<TappedBus>>& v) {
  std::vector<can::Bus*> out;
  for (const auto& p : v) out.push_back(p.get());
  return out;
}

std::size_t bus_index(const Config& cfg, const std::string& name) {
  for (std::size_t i = 0; i < cfg.buses.size(); ++i) {
    if (cfg.buses[i].name == name) return i;
  }
  throw ConfigError("joint refers to unknown bus '" + name + "'");  // the validator prevents this
}

void pin_to_cpu(pthread_attr_t& attr, int cpu) {
  if (cpu < 0) return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  pthread_attr_setaffinity_np(&attr, sizeof(set), &set);
}

}  // namespace

// A protocol that latches its commands on SYNC gets one on its bus whatever the file says; a bus
// whose drives consume the daemon's heartbeat gets it three times per shortest drive timeout.
rt::LoopBusOptions Runtime::bus_options(const BusConfig& b) {
  rt::LoopBusOptions o;
  o.send_sync = bus_sends_sync(config_, b);
  o.rates = {static_cast<double>(b.bitrate), static_cast<double>(b.data_bitrate > 0 ? b.data_bitrate : b.bitrate)};
  sync_bus_.push_back(o.send_sync);
  if (const std::uint32_t heartbeat_ms = bus_heartbeat_ms(config_, b); heartbeat_ms > 0) {
    // Rounded down: the heartbeat comes no later than a third of the timeout.
    o.heartbeat_cycles = std::max<std::uint32_t>(
        1, static_cast<std::uint32_t>(static_cast<double>(heartbeat_ms) * config_.loop.rate_hz / 1000.0));
    o.heartbeat_node_id = b.heartbeat_node_id;
  }
  return o;
}

Runtime::Runtime(Config config, BusFactory open_bus)
    : config_(std::move(config)), stall_(static_cast<std::int64_t>(config_.loop.stall_ms) * 1'000'000) {
  for (const auto& b : config_.buses) {
    // Only servoloopd's own SocketCAN buses are checked against their interface's bit timing.
    std::unique_ptr<can::Bus> bus = open_bus ? open_bus(b) : open_checked_bus(b, bus_checks_);
    if (!bus) throw CanError("bus '" + b.name + "': the bus factory returned no bus");
    buses_.push_back(std::make_unique<TappedBus>(std::move(bus), frame_tap_, static_cast<std::uint8_t>(buses_.size())));
  }
  std::vector<rt::LoopJoint> joints;
  std::vector<rt::ControllerGroup> groups;
  for (std::size_t i = 0; i < config_.joints.size(); ++i) {
    const JointConfig& j = config_.joints[i];
    const std::size_t bus = bus_index(config_, j.bus);
    drives_.push_back(make_drive(j, config_.buses[bus].heartbeat_node_id));
    rt::LoopJoint lj;
    lj.drive = drives_.back().get();
    lj.bus = bus;
    lj.torque_limit_nm = j.torque_limit_nm;
    lj.limits = joint_limits(j, config_.loop.rate_hz);
    lj.reaction = joint_reaction(j, config_.loop.rate_hz);
    lj.setpoint_limits = setpoint_limits(j);
    lj.mode = j.drive_control.mode;
    estimators_.push_back(make_estimator(j, *drives_.back(), config_.loop.rate_hz));
    lj.estimator = estimators_.back().get();
    joints.push_back(lj);
    if (!j.group.empty()) continue;
    controllers_.push_back(make_controller(j, config_.loop.rate_hz));
    groups.push_back({controllers_.back().get(), {i}});
  }
  for (const GroupConfig& g : config_.groups) {
    controllers_.push_back(make_group_controller(g, config_));
    groups.push_back({controllers_.back().get(), g.indices});
  }
  rt::LoopParams lp;
  lp.rate_hz = config_.loop.rate_hz;
  lp.telemetry_decimation = config_.telemetry.decimation;
  const LoopConfig& lc = config_.loop;
  lp.supervisor.feedback_timeout_cycles = cycles_of_ms(lc.feedback_timeout_ms, lc.rate_hz);
  lp.supervisor.overrun_limit = lc.overrun_limit;
  lp.supervisor.tx_blocked_cycles = lc.tx_blocked_cycles;
  lp.stop_cycles = lc.stop_cycles;
  lp.recovery_cycles = cycles_of_ms(lc.reset_timeout_ms, lc.rate_hz);
  lp.enable_round_cycles = cycles_of_ms(10, lc.rate_hz);
  for (const BusConfig& b : config_.buses) lp.buses.push_back(bus_options(b));
  for (const auto& bus : buses_) reopeners_.emplace_back(*bus);
  loop_ = std::make_unique<rt::ControlLoop>(lp, raw(buses_), std::move(joints), std::move(groups),
                                            config_.telemetry.ring_capacity);
}

// Every way out of a Runtime whose drives got an enable frame disables them: an exception or an
// early return after enable() unwinds through here.
Runtime::~Runtime() {
  if (thread_started_ || enabled_) stop();
}

void Runtime::request_stop() noexcept {
  stop_.store(true, std::memory_order_release);
  if (loop_) loop_->request_stop();
}

void Runtime::send_to_all(std::size_t (drivers::Drive::*encode)(std::span<can::Frame>) noexcept, bool only_unready) {
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    const bool is_ready = drives_[i]->ready() && drives_[i]->feedback_count() > 0;
    std::vector<can::Frame> frames(drives_[i]->max_frames_per_call());
    std::size_t n = 0;
    if (!only_unready || !is_ready) {
      n = ((*drives_[i]).*encode)(frames);
    } else {
      // A drive that is ready keeps hearing from us while the others get there, so that its own
      // command watchdog (ODrive's, an MIT actuator's timeout) does not trip before the loop runs.
      n = drives_[i]->encode_command(drivers::resting_command(*drives_[i]), frames);
    }
    can::Bus& bus = *buses_[loop_->joint_bus(i)];
    for (std::size_t k = 0; k < n; ++k) {
      // Outside the loop a full transmit queue is worth a short wait rather than a lost frame.
      for (int attempt = 0; attempt < 100 && bus.send(frames[k]) == can::SendStatus::kWouldBlock; ++attempt) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    }
  }
}

void Runtime::configure_nodes() {
  // Frames of other drives read while a node's set-up waits for its answers go to their drives.
  const drivers::FrameSink others = [this](const can::Frame& f) {
    for (auto& d : drives_) d->handle(f);
  };
  drive_checks_.clear();
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    const JointConfig& j = config_.joints[i];
    const drivers::ProtocolInfo& protocol = *j.protocol;
    drivers::WatchdogCheck check;
    if (protocol.set_up != nullptr) {
      check = protocol.set_up(*buses_[loop_->joint_bus(i)], *drives_[i], others);
    } else if (j.drive_timeout_stated) {
      check = {true, std::to_string(j.drive.timeout_ms) + " ms as stated in drive.timeout_ms (" +
                         std::string(protocol.name) + " drives cannot be read over CAN)"};
    } else {
      check = {false, "no drive.timeout_ms stated, and " + std::string(protocol.name) +
                          " drives cannot be set or read over CAN"};
    }
    const std::string who = j.name + " (" + std::string(protocol.name) + " node " + std::to_string(j.node_id) +
                            " on bus " + j.bus + ")";
    if (!check.confirmed && config_.loop.require_drive_watchdog) {
      throw ProtocolError(who + ": the drive's own command timeout is not confirmed: " + check.detail +
                          "; without it a killed servoloopd leaves the drive running its last command. "
                          "Fix the drive, or set loop.require_drive_watchdog = false to start anyway");
    }
    drive_checks_.push_back((check.confirmed ? "" : "WARNING: not confirmed: ") + who + ": drive timeout " +
                            check.detail);
  }
}

void Runtime::send_sync() {
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    if (!sync_bus_[b]) continue;
    can::Frame sync;
    drivers::canopen::encode_sync(sync);
    buses_[b]->send(sync);
  }
}

void Runtime::enable(std::chrono::milliseconds timeout) {
  enabled_ = true;  // from the first frame on, leaving disables (~Runtime)
  configure_nodes();
  const std::int64_t deadline = monotonic_ns() + static_cast<std::int64_t>(timeout.count()) * 1'000'000;
  auto all_answered = [&] {
    for (const auto& d : drives_) {
      if (d->feedback_count() == 0 || !d->ready()) return false;
    }
    return true;
  };
  // Enabling takes rounds for some drives (CiA 402: one state-machine step per RPDO + SYNC):
  // repeat the enable frames of the drives not ready yet until every drive is ready and answers.
  constexpr std::int64_t kRoundNs = 10'000'000;
  std::int64_t next_round = 0;
  while (!all_answered() && monotonic_ns() < deadline) {
    if (monotonic_ns() >= next_round) {
      send_to_all(&drivers::Drive::encode_enable, /*only_unready=*/next_round != 0);
      send_sync();
      next_round = monotonic_ns() + kRoundNs;
    }
    for (const auto& b : buses_) b->wait_readable(2'000'000);
    loop_->read_feedback();
  }
  if (!all_answered()) {
    std::string silent;
    for (std::size_t i = 0; i < drives_.size(); ++i) {
      if (drives_[i]->feedback_count() != 0 && drives_[i]->ready()) continue;
      const JointConfig& j = config_.joints[i];
      silent += (silent.empty() ? "" : ", ") + j.name + " (" + std::string(j.protocol->name) + " node " +
                std::to_string(j.node_id) + " on bus " + j.bus +
                (drives_[i]->feedback_count() != 0 ? ": answers but is not ready" : "") + ")";
    }
    send_to_all(&drivers::Drive::encode_disable);
    send_sync();
    throw TimeoutError("no reply within " + std::to_string(timeout.count()) + " ms from: " + silent +
                       "; is the drive powered and on that bus (or servoloop-sim running)?");
  }
  rt::SetpointTable table;
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    const auto& init = config_.joints[i].initial_setpoint_rad;
    table.joints[i].position_rad = init ? *init : drives_[i]->state().position_rad;
  }
  loop_->setpoints().store(table);
  loop_->arm();
}

void Runtime::service_buses(std::int64_t now_ns) {
  for (auto& r : reopeners_) r.poll(now_ns);
}

void* Runtime::thread_main(void* self) {
  auto* rt = static_cast<Runtime*>(self);
  rt->loop_->run(*rt->stop_signal_);
  return nullptr;
}

void Runtime::start(const std::atomic<bool>* stop_signal) {
  stop_signal_ = stop_signal != nullptr ? stop_signal : &stop_;
  stall_frames_ = emergency_frames();  // before the thread owns the drives
  const LoopConfig& lc = config_.loop;
  if (lc.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      realtime_.memory_locked = true;
    } else {
      realtime_.notes.push_back(std::string("mlockall failed: ") + std::strerror(errno) +
                                " (raise RLIMIT_MEMLOCK or grant CAP_IPC_LOCK)");
    }
  }
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  if (lc.priority > 0) {
    sched_param sp{};
    sp.sched_priority = lc.priority;
    pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
    pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
    pthread_attr_setschedparam(&attr, &sp);
  }
  pin_to_cpu(attr, lc.cpu);
  int rc = pthread_create(&thread_, &attr, &Runtime::thread_main, this);
  if (rc == EPERM && (lc.priority > 0 || lc.cpu >= 0)) {
    realtime_.notes.push_back("SCHED_FIFO priority " + std::to_string(lc.priority) +
                              " not permitted (run as root, grant CAP_SYS_NICE or set rtprio in limits.conf);"
                              " running with the default scheduler");
    pthread_attr_destroy(&attr);
    pthread_attr_init(&attr);
    pin_to_cpu(attr, lc.cpu);
    rc = pthread_create(&thread_, &attr, &Runtime::thread_main, this);
  }
  pthread_attr_destroy(&attr);
  if (rc != 0) throw RealtimeError(std::string("cannot start the control thread: ") + std::strerror(rc));
  thread_started_ = true;
  pthread_setname_np(thread_, "servoloop-rt");
  int policy = 0;
  sched_param sp{};
  if (pthread_getschedparam(thread_, &policy, &sp) == 0) {
    realtime_.sched_fifo = policy == SCHED_FIFO;
    realtime_.priority = sp.sched_priority;
  }
  if (lc.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    realtime_.cpu_pinned = pthread_getaffinity_np(thread_, sizeof(set), &set) == 0 && CPU_ISSET(lc.cpu, &set) &&
                           CPU_COUNT(&set) == 1;
  }
}

void Runtime::stop() {
  if (thread_started_) {
    // The control thread sends the disable frames itself (the stop sequence, LoopParams::
    // stop_cycles cycles), so no other thread's latency is on the path; join waits for its end.
    request_stop();
    // The stop brakes for up to fault.disable_ms first; a control thread that stalls meanwhile is
    // found here as it would be by the socket thread, and its drives disabled from this thread.
    for (;;) {
      timespec until{};
      clock_gettime(CLOCK_REALTIME, &until);
      until.tv_nsec += 20'000'000;
      if (until.tv_nsec >= 1'000'000'000) {
        until.tv_nsec -= 1'000'000'000;
        ++until.tv_sec;
      }
      if (pthread_timedjoin_np(thread_, nullptr, &until) != ETIMEDOUT) break;
      check_liveness(monotonic_ns());
    }
    thread_started_ = false;
    // A bus that refused the stop sequence's frames gets them from here, where a full transmit
    // queue is worth a wait (send_to_all retries).
    if (loop_->status().load().stop_frames_refused > 0) {
      send_to_all(&drivers::Drive::encode_disable);
      send_sync();
    }
  } else {
    send_to_all(&drivers::Drive::encode_disable);
    send_sync();
  }
  enabled_ = false;
}

bool Runtime::check_liveness(std::int64_t now_ns) {
  if (!thread_started_ || stall_.stalled()) return stall_.stalled();
  const rt::TelemetryRecord last = loop_->status().load().last;
  // A stopped loop ends its cycles on purpose; one still stopping (braking its joints to rest for
  // up to fault.disable_ms) keeps cycling, and is watched like a running one.
  if (last.state == rt::LoopState::kStopped || !stall_.update(last.cycle, now_ns)) return false;
  // The control thread is not cycling, so it is not sending either: the buses are ours.
  for (const EmergencyFrame& f : stall_frames_) f.bus->send(f.frame);
  request_stop();
  return true;
}

std::vector<EmergencyFrame> Runtime::emergency_frames() const {
  std::vector<EmergencyFrame> out;
  for (std::size_t b = 0; b < buses_.size(); ++b) {
    for (std::size_t i = 0; i < drives_.size(); ++i) {
      if (loop_->joint_bus(i) != b) continue;
      std::vector<can::Frame> frames(drives_[i]->max_frames_per_call());
      frames.resize(drives_[i]->encode_disable(frames));
      for (const can::Frame& f : frames) out.push_back({buses_[b].get(), f});
    }
    if (sync_bus_[b]) {
      can::Frame sync;
      drivers::canopen::encode_sync(sync);
      out.push_back({buses_[b].get(), sync});
    }
  }
  return out;
}

std::optional<std::size_t> Runtime::joint_index(std::string_view name) const {
  for (std::size_t i = 0; i < config_.joints.size(); ++i) {
    if (config_.joints[i].name == name) return i;
  }
  return std::nullopt;
}

std::string Runtime::set_setpoint(std::string_view joint, double position_rad, double velocity_rad_s,
                                  double torque_ff_nm) {
  const auto idx = joint_index(joint);
  if (!idx) {
    std::string known;
    for (const auto& j : config_.joints) known += (known.empty() ? "" : ", ") + j.name;
    return "unknown joint '" + std::string(joint) + "' (joints: " + known + ")";
  }
  const JointConfig& j = config_.joints[*idx];
  if (!std::isfinite(position_rad) || !std::isfinite(velocity_rad_s) || !std::isfinite(torque_ff_nm)) {
    return "setpoint values must be finite numbers";
  }
  using detail::format_number;
  if (position_rad < j.position_min_rad || position_rad > j.position_max_rad) {
    return "position " + format_number(position_rad) + " rad is outside the limits of joint '" + j.name + "' [" +
           format_number(j.position_min_rad) + ", " + format_number(j.position_max_rad) + "]";
  }
  if (std::fabs(velocity_rad_s) > j.velocity_limit_rad_s) {
    return "velocity " + format_number(velocity_rad_s) + " rad/s exceeds the velocity_limit of joint '" + j.name +
           "' (" + format_number(j.velocity_limit_rad_s) + ")";
  }
  if (std::fabs(torque_ff_nm) > j.torque_limit_nm) {
    return "torque_ff " + format_number(torque_ff_nm) + " N m exceeds the torque_limit of joint '" + j.name + "' (" +
           format_number(j.torque_limit_nm) + ")";
  }
  rt::SetpointTable table = loop_->setpoints().load();
  table.joints[*idx] = {position_rad, velocity_rad_s, 0.0, torque_ff_nm};
  loop_->setpoints().store(table);
  return {};
}

}  // namespace servoloop::daemon
