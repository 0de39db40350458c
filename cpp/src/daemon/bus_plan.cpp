#include "servoloop/daemon/bus_plan.hpp"

#include <algorithm>
#include <cstdio>

#include "factories.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/drivers/canopen_codec.hpp"

namespace servoloop::daemon {

bool bus_sends_sync(const Config& config, const BusConfig& bus) {
  if (bus.sync) return true;
  return std::any_of(config.joints.begin(), config.joints.end(),
                     [&](const JointConfig& j) { return j.bus == bus.name && j.protocol->needs_sync; });
}

std::uint32_t bus_heartbeat_ms(const Config& config, const BusConfig& bus) {
  std::uint32_t ms = 0;
  for (const JointConfig& j : config.joints) {
    if (j.bus != bus.name || !j.protocol->needs_heartbeat) continue;
    const std::uint32_t every = std::max<std::uint32_t>(1, j.drive.timeout_ms / 3);
    ms = ms == 0 ? every : std::min(ms, every);
  }
  return ms;
}

BusPlan plan_bus(const Config& config, const BusConfig& bus) {
  BusPlan plan;
  plan.bus = bus.name;
  plan.rates = {static_cast<double>(bus.bitrate),
                static_cast<double>(bus.data_bitrate != 0 ? bus.data_bitrate : bus.bitrate)};
  for (const JointConfig& j : config.joints) {
    if (j.bus != bus.name) continue;
    plan.joints.push_back(j.name);
    for (can::PlannedFrame f : make_drive(j, bus.heartbeat_node_id)->planned_frames()) {
      f.what = j.name + ": " + f.what;
      plan.frames.push_back(std::move(f));
    }
  }
  if (bus_sends_sync(config, bus)) plan.frames.push_back({"bus: SYNC", {.len = 0}, 1.0, 0.0});
  if (const std::uint32_t ms = bus_heartbeat_ms(config, bus); ms > 0) {
    plan.frames.push_back({"bus: servoloopd heartbeat", {.len = 1}, 0.0, 1000.0 / ms});
  }
  plan.load = can::bus_load(plan.frames, plan.rates, config.loop.rate_hz);
  return plan;
}

std::string bus_plan_table(const std::vector<BusPlan>& plans, double rate_hz) {
  std::string out;
  char line[256];
  for (const BusPlan& p : plans) {
    std::snprintf(line, sizeof(line), "bus %s at %.0f kbit/s, %g Hz: %.1f %% of the bus (worst case %.1f %%)\n",
                  p.bus.c_str(), p.rates.bitrate / 1e3, rate_hz, 100.0 * p.load.load_nominal,
                  100.0 * p.load.load_worst);
    out += line;
    for (const can::PlannedFrame& f : p.frames) {
      const double per_cycle = f.per_cycle + f.per_second / rate_hz;
      std::snprintf(line, sizeof(line), "  %-40s %2u bytes  %7.3f per cycle  %6.1f us worst\n", f.what.c_str(),
                    static_cast<unsigned>(f.shape.len), per_cycle,
                    1e6 * per_cycle * can::frame_time_s(f.shape, p.rates, true));
      out += line;
    }
  }
  return out;
}

}  // namespace servoloop::daemon
