#include "servoloop/drivers/odrive_endpoint_client.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"

namespace servoloop::drivers::odrive {

namespace {

// A wait_readable slice, as canopen::SdoClient: poll() runs often in lockstep, a real bus does
// not spin.
constexpr std::int64_t kWaitSliceNs = 1'000'000;

std::string endpoint_text(std::uint16_t id) { return "endpoint " + std::to_string(id); }

std::string seconds_text(float s) {
  char b[32];
  std::snprintf(b, sizeof b, "%g s", static_cast<double>(s));
  return b;
}

}  // namespace

EndpointClient::EndpointClient(can::Bus& bus, std::uint32_t node_id, EndpointClientParams params)
    : bus_(bus), node_id_(node_id), params_(std::move(params)) {
  if (node_id_ >= kBroadcastNodeId) {
    throw ConfigError("odrive endpoint client: node id " + std::to_string(node_id_) +
                      " is out of range (accepted: 0..62; 63 is CANSimple's broadcast id)");
  }
  if (params_.timeout_ns <= 0 || params_.retries < 0) {
    throw ConfigError("odrive endpoint client for node " + std::to_string(node_id_) +
                      ": timeout must be > 0 ns and retries >= 0 (got timeout " + std::to_string(params_.timeout_ns) +
                      " ns, retries " + std::to_string(params_.retries) + ")");
  }
}

void EndpointClient::send(const can::Frame& frame, const std::string& what) {
  if (bus_.send(frame) != can::SendStatus::kOk) {
    throw CanError("odrive node " + std::to_string(node_id_) + ": " + what + " could not be sent (bus error " +
                   std::to_string(bus_.last_error()) + ")");
  }
  ++counters_.requests;
}

can::Frame EndpointClient::transact(const can::Frame& frame, const std::function<bool(const can::Frame&)>& accept,
                                    const std::string& what, int attempts) {
  std::array<can::Frame, 16> rx{};
  for (int attempt = 0; attempt < attempts; ++attempt) {
    send(frame, what);
    const std::int64_t deadline = monotonic_ns() + params_.timeout_ns;
    while (true) {
      if (params_.poll) params_.poll();
      const std::size_t n = bus_.receive(rx);
      for (std::size_t i = 0; i < n; ++i) {
        if (accept(rx[i])) {
          ++counters_.replies;
          // The rest of this batch belongs to other drives.
          for (std::size_t k = i + 1; k < n; ++k) {
            ++counters_.ignored;
            if (params_.on_frame) params_.on_frame(rx[k]);
          }
          return rx[i];
        }
        ++counters_.ignored;
        if (params_.on_frame) params_.on_frame(rx[i]);
      }
      const std::int64_t left = deadline - monotonic_ns();
      if (left <= 0) break;
      if (n == 0) bus_.wait_readable(std::min(left, kWaitSliceNs));
    }
    ++counters_.timeouts;
  }
  throw TimeoutError("odrive node " + std::to_string(node_id_) + ": no reply to " + what + " within " +
                     std::to_string(params_.timeout_ns / 1'000'000) + " ms (" + std::to_string(attempts) +
                     (attempts == 1 ? " attempt)" : " attempts)"));
}

Version EndpointClient::read_version() {
  can::Frame request;
  request.id = can_id(node_id_, Cmd::kGetVersion);
  request.len = 0;  // a data frame without data, as ODrive's can_param_access.py asks
  const std::uint32_t id = request.id;
  const can::Frame reply = transact(
      request,
      [id](const can::Frame& f) {
        return !f.extended && !f.fd && !f.rtr && f.id == id && f.len >= Version::kMinLength;
      },
      "Get_Version", params_.retries + 1);
  const auto d = decode(reply);
  return std::get<Version>(d->message);  // accept() checked id and length
}

can::Frame EndpointClient::transact_sdo(const RxSdo& request, const std::string& what, int attempts) {
  can::Frame f;
  encode(node_id_, Message{request}, f);
  const std::uint32_t reply_id = can_id(node_id_, Cmd::kTxSdo);
  const std::uint16_t endpoint = request.endpoint_id;
  return transact(
      f,
      [reply_id, endpoint](const can::Frame& r) {
        if (r.extended || r.fd || r.rtr || r.id != reply_id || r.len < TxSdo::kMinLength) return false;
        return static_cast<std::uint16_t>(r.data[1] | (r.data[2] << 8)) == endpoint;
      },
      what, attempts);
}

std::array<std::uint8_t, kSdoValueBytes> EndpointClient::read(std::uint16_t endpoint_id) {
  const can::Frame reply = transact_sdo(sdo_read(endpoint_id), "RxSdo read of " + endpoint_text(endpoint_id),
                                        params_.retries + 1);
  const auto d = decode(reply);
  if (!d || !std::holds_alternative<TxSdo>(d->message)) {
    throw ProtocolError("odrive node " + std::to_string(node_id_) + ": malformed TxSdo for " +
                        endpoint_text(endpoint_id));
  }
  return std::get<TxSdo>(d->message).value;
}

void EndpointClient::write(const RxSdo& m, std::uint16_t endpoint_id, bool confirmed) {
  const std::string what = "RxSdo write of " + endpoint_text(endpoint_id);
  if (confirmed) {
    // A repeated write is harmless, so a lost confirmation is retried like a read.
    (void)transact_sdo(m, what, params_.retries + 1);
    return;
  }
  can::Frame f;
  encode(node_id_, Message{m}, f);
  send(f, what);
}

void EndpointClient::write_float(std::uint16_t endpoint_id, float value, bool confirmed) {
  write(sdo_write_float(endpoint_id, value), endpoint_id, confirmed);
}

void EndpointClient::write_bool(std::uint16_t endpoint_id, bool value, bool confirmed) {
  write(sdo_write_bool(endpoint_id, value), endpoint_id, confirmed);
}

WatchdogCheck set_up_watchdog(EndpointClient& client, const EndpointIds& endpoints, std::uint32_t timeout_ms) {
  const std::string node = "odrive node " + std::to_string(client.node_id());
  const std::string ids = std::to_string(endpoints.watchdog_timeout_id) + "/" + std::to_string(endpoints.enable_watchdog_id);
  const Version v = client.read_version();
  const FirmwareVersion fw = firmware_of(v);
  const HardwareVersion hw = hardware_of(v);
  if (fw != endpoints.firmware || hw != endpoints.hardware) {
    return {false, node + ": reports firmware " + to_string(fw) + " on hardware " + to_string(hw) +
                       ", but the watchdog endpoint ids " + ids + " are those of firmware " +
                       to_string(endpoints.firmware) + " on hardware " + to_string(endpoints.hardware) +
                       "; axis watchdog not configured (give the ids of this firmware's flat_endpoints.json)"};
  }
  const bool confirmed_writes = fw >= kFirstFirmwareConfirmingWrites;
  const float timeout_s = static_cast<float>(timeout_ms) / 1000.0F;
  // Timeout first: enabling with the old timeout (0 by default) would trip at once.
  client.write_float(endpoints.watchdog_timeout_id, timeout_s, confirmed_writes);
  client.write_bool(endpoints.enable_watchdog_id, true, confirmed_writes);
  const float timeout_back = sdo_float(client.read(endpoints.watchdog_timeout_id));
  const std::uint32_t enable_back = sdo_u32(client.read(endpoints.enable_watchdog_id)) & 0xFFU;
  if (!(timeout_back == timeout_s)) {
    return {false, node + ": axis0.config.watchdog_timeout (endpoint " + std::to_string(endpoints.watchdog_timeout_id) +
                       ") reads back " + seconds_text(timeout_back) + " after writing " + seconds_text(timeout_s)};
  }
  if (enable_back != 1) {
    return {false, node + ": axis0.config.enable_watchdog (endpoint " + std::to_string(endpoints.enable_watchdog_id) +
                       ") reads back " + std::to_string(enable_back) + " after writing true"};
  }
  return {true, "axis watchdog " + seconds_text(timeout_back) + " enabled, read back (firmware " + to_string(fw) +
                    ", endpoints " + ids + ")"};
}

std::string set_up_gains(EndpointClient& client, const EndpointIds& endpoints, float pos_gain, float vel_gain,
                         float vel_integrator_gain, bool position_mode) {
  const std::string node = "odrive node " + std::to_string(client.node_id());
  const FirmwareVersion fw = firmware_of(client.read_version());
  if (fw != endpoints.firmware) {
    return "controller gains not read back (firmware " + to_string(fw) + ", the gain endpoint ids are those of " +
           to_string(endpoints.firmware) + "); they are sent at enable";
  }
  const bool confirmed_writes = fw >= kFirstFirmwareConfirmingWrites;
  struct Gain {
    const char* name;
    std::uint16_t id;
    float value;
  };
  std::vector<Gain> gains;
  if (position_mode) gains.push_back({"pos_gain", endpoints.pos_gain_id, pos_gain});
  gains.push_back({"vel_gain", endpoints.vel_gain_id, vel_gain});
  gains.push_back({"vel_integrator_gain", endpoints.vel_integrator_gain_id, vel_integrator_gain});
  std::string out = "controller gains";
  for (const Gain& g : gains) {
    client.write_float(g.id, g.value, confirmed_writes);
    const float back = sdo_float(client.read(g.id));
    if (!(back == g.value)) {
      throw ProtocolError(node + ": axis0.controller.config." + g.name + " (endpoint " + std::to_string(g.id) +
                          ") reads back " + std::to_string(back) + " after writing " + std::to_string(g.value) +
                          ": the axis would not run the configured drive-side gains");
    }
    out += ' ';
    out += g.name;
    out += ' ';
    out += std::to_string(back);
  }
  out += " written and read back";
  return out;
}

}  // namespace servoloop::drivers::odrive
