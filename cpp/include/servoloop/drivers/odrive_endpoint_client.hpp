#pragma once
// odrive::EndpointClient: reads and writes ODrive endpoints (flat_endpoints.json ids) over
// CANSimple RxSdo/TxSdo at set-up time, blocking on a can::Bus with a deadline, the way
// canopen::SdoClient waits for its answers; and set_up_watchdog, which sets the axis watchdog
// with it and reads it back. Not for the control loop: it allocates, blocks and throws.
// See docs/protocols/odrive.md ("Axis watchdog over CAN").
#include <array>
#include <cstdint>
#include <functional>

#include "servoloop/can/bus.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/drivers/protocols.hpp"

namespace servoloop::drivers::odrive {

/// How an EndpointClient waits.
struct EndpointClientParams {
  std::int64_t timeout_ns = 200'000'000;  ///< wait for each reply [ns] (> 0)
  int retries = 2;                        ///< extra attempts of a request that got no reply (>= 0)
  /// Called each time the client is about to wait; lockstep tests advance the simulated axis here
  /// (VirtualBus never blocks). Empty for real buses.
  std::function<void()> poll{};
  /// Receives the frames read while waiting that are not this client's replies; empty = drop them.
  std::function<void(const can::Frame&)> on_frame{};
};

/// Counters of an EndpointClient (diagnostics).
struct EndpointClientCounters {
  std::uint64_t requests = 0;  ///< frames sent (Get_Version requests, RxSdo reads and writes)
  std::uint64_t replies = 0;   ///< replies taken (Get_Version, TxSdo)
  std::uint64_t timeouts = 0;  ///< waits that ran out (each retry counts)
  std::uint64_t ignored = 0;   ///< frames read while waiting that were not our replies
};

class EndpointClient {
 public:
  /// The bus must outlive the client. Throws ConfigError for a node id outside 0..62 or bad params.
  EndpointClient(can::Bus& bus, std::uint32_t node_id, EndpointClientParams params = {});

  /// Get_Version, asked by an empty data frame as ODrive's own examples do. TimeoutError when
  /// the node does not answer.
  Version read_version();
  /// The value bytes of endpoint_id (RxSdo read, TxSdo reply). TimeoutError when no reply.
  std::array<std::uint8_t, kSdoValueBytes> read(std::uint16_t endpoint_id);
  /// Write a float32 endpoint; with confirmed (firmware 0.6.11 and later) wait for its TxSdo.
  void write_float(std::uint16_t endpoint_id, float value, bool confirmed);
  /// Write a bool endpoint; with confirmed (firmware 0.6.11 and later) wait for its TxSdo.
  void write_bool(std::uint16_t endpoint_id, bool value, bool confirmed);

  std::uint32_t node_id() const noexcept { return node_id_; }
  const EndpointClientCounters& counters() const noexcept { return counters_; }

 private:
  void send(const can::Frame& frame, const std::string& what);
  /// One RxSdo write; with confirmed, waits for (and retries until) its TxSdo.
  void write(const RxSdo& m, std::uint16_t endpoint_id, bool confirmed);
  // Send frame and wait for a reply accept() takes, attempts times; TimeoutError naming what.
  can::Frame transact(const can::Frame& frame, const std::function<bool(const can::Frame&)>& accept,
                      const std::string& what, int attempts);
  can::Frame transact_sdo(const RxSdo& request, const std::string& what, int attempts);

  can::Bus& bus_;
  std::uint32_t node_id_;
  EndpointClientParams params_;
  EndpointClientCounters counters_{};
};

/// Set the axis watchdog of the client's node: read Get_Version and compare it with the version
/// the endpoint ids belong to; write watchdog_timeout = timeout_ms / 1000 [s] and enable_watchdog
/// = true; read both back. confirmed = true with what was read back; confirmed = false with why
/// when the version differs (nothing is written then: the ids may mean other endpoints) or a
/// value read back differs. TimeoutError (naming node and request) when the node does not answer.
WatchdogCheck set_up_watchdog(EndpointClient& client, const EndpointIds& endpoints, std::uint32_t timeout_ms);

/// Write the controller gains the config gives the axis (pos_gain only when position_mode) over
/// their endpoints and read each back; returns what was read back. When the node reports another
/// firmware than the ids belong to, nothing is written and the text says the gains were not read
/// back (Set_Pos_Gain / Set_Vel_Gains at enable still set them). ProtocolError when a value reads
/// back different (the axis would run other gains than configured); TimeoutError when it is silent.
std::string set_up_gains(EndpointClient& client, const EndpointIds& endpoints, float pos_gain, float vel_gain,
                         float vel_integrator_gain, bool position_mode);

}  // namespace servoloop::drivers::odrive
