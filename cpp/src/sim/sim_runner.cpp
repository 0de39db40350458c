#include "servoloop/sim/sim_runner.hpp"

#include <algorithm>
#include <string>

#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"

namespace servoloop::sim {

void validate(const SimRunnerParams& p) {
  if (p.substep_ns <= 0) throw ConfigError("sim runner: substep must be > 0 ns");
  if (p.max_catch_up_ns < p.substep_ns) {
    throw ConfigError("sim runner: max catch-up (" + std::to_string(p.max_catch_up_ns) +
                      " ns) must be at least one substep (" + std::to_string(p.substep_ns) + " ns)");
  }
  if (p.poll_ns <= 0) throw ConfigError("sim runner: poll interval must be > 0 ns");
}

SimRunner::SimRunner(can::Bus& bus, const SimRunnerParams& params)
    : bus_(bus), params_(params), substep_s_(static_cast<double>(params.substep_ns) * 1e-9) {
  validate(params_);
}

SimulatedDrive& SimRunner::add(std::unique_ptr<SimulatedDrive> drive) {
  for (const auto& d : drives_) {
    if (d->protocol() == drive->protocol() && d->node_id() == drive->node_id()) {
      throw ConfigError("sim runner: two simulated " + std::string(drive->protocol()) + " drives with node id " +
                        std::to_string(drive->node_id()));
    }
  }
  drives_.push_back(std::move(drive));
  return *drives_.back();
}

RobotPlant& SimRunner::add_plant(std::unique_ptr<RobotPlant> plant) {
  plants_.push_back(std::move(plant));
  return *plants_.back();
}

SimulatedMitDrive& SimRunner::add_drive(const SimulatedMitDriveParams& drive, const DcMotorParams& motor,
                                        double position_rad) {
  auto d = std::make_unique<SimulatedMitDrive>(drive, motor, position_rad);
  SimulatedMitDrive& ref = *d;
  add(std::move(d));
  return ref;
}

void SimRunner::send(std::span<const can::Frame> frames) noexcept {
  for (const auto& f : frames) {
    if (bus_.send(f) == can::SendStatus::kOk) {
      ++counters_.tx_frames;
    } else {
      ++counters_.tx_failed;
    }
  }
}

void SimRunner::dispatch(const can::Frame& frame) noexcept {
  bool claimed = false;
  for (auto& d : drives_) {
    const SimHandleResult r = d->handle(frame, sim_time_ns_, out_);
    claimed = claimed || r.mine;
    send(std::span<const can::Frame>(out_.data(), std::min(r.replies, out_.size())));
  }
  if (!claimed) ++counters_.unclaimed;
}

std::size_t SimRunner::serve() noexcept {
  std::size_t total = 0;
  for (;;) {
    const std::size_t n = bus_.receive(rx_);
    for (std::size_t i = 0; i < n; ++i) dispatch(rx_[i]);
    total += n;
    counters_.rx_frames += n;
    if (n < rx_.size()) return total;
  }
}

void SimRunner::advance(std::int64_t dt_ns) noexcept {
  if (dt_ns <= 0) return;
  pending_ns_ += dt_ns;
  const std::int64_t steps = pending_ns_ / params_.substep_ns;
  pending_ns_ -= steps * params_.substep_ns;
  for (std::int64_t k = 0; k < steps; ++k) {
    sim_time_ns_ += params_.substep_ns;
    for (auto& d : drives_) {
      const std::size_t n = d->step(substep_s_, sim_time_ns_, out_);
      send(std::span<const can::Frame>(out_.data(), std::min(n, out_.size())));
    }
    for (auto& p : plants_) p->step(substep_s_);
  }
  counters_.substeps += static_cast<std::uint64_t>(steps);
}

void SimRunner::step(std::int64_t dt_ns) noexcept {
  serve();
  advance(dt_ns);
}

void SimRunner::catch_up_to(std::int64_t now_ns) noexcept {
  std::int64_t elapsed = now_ns - last_wall_ns_;
  last_wall_ns_ = now_ns;
  if (elapsed > params_.max_catch_up_ns) {
    // After a long stall (debugger, suspended VM) integrating all of it at once would freeze
    // the bus for as long; the plant jumps over the excess instead.
    ++counters_.stalls;
    counters_.dropped_ns += elapsed - params_.max_catch_up_ns;
    elapsed = params_.max_catch_up_ns;
  }
  advance(elapsed);
}

void SimRunner::run(const std::atomic<bool>& stop, std::int64_t duration_ns,
                    const std::atomic<bool>* wake) noexcept {
  const std::int64_t start = monotonic_ns();
  if (last_wall_ns_ < 0) last_wall_ns_ = start;
  const auto should_return = [&](std::int64_t now) {
    return stop.load(std::memory_order_relaxed) || (wake && wake->load(std::memory_order_relaxed)) ||
           (duration_ns >= 0 && now - start >= duration_ns);
  };
  for (std::int64_t now = start; !should_return(now); now = monotonic_ns()) {
    bus_.wait_readable(params_.poll_ns);
    catch_up_to(monotonic_ns());
    serve();
  }
}

}  // namespace servoloop::sim
