#pragma once
// Setup-time CANopen master services: NMT commands and PDO configuration over SDO. They block,
// allocate and throw; the control loop never calls them.
#include <cstdint>

#include "servoloop/can/bus.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"

namespace servoloop::drivers::canopen {

/// Transmission type "synchronous, every SYNC" (1..240 = every n-th SYNC).
inline constexpr std::uint8_t kTransmitEverySync = 1;

/// One PDO as the master configures it.
struct PdoConfig {
  std::uint8_t number = 1;                             ///< PDO number 1..4 (predefined COB-IDs)
  PdoMapping mapping{};                                ///< mapped objects, in frame order
  std::uint8_t transmission_type = kTransmitEverySync; ///< 1..240 synchronous, 254/255 event driven
};

/// Throws ConfigError naming the node, the PDO and what is accepted.
void validate(const PdoConfig& pdo, std::uint8_t node_id, bool receive);

/// Configure one PDO of the node over SDO: disable it (COB-ID bit 31), clear the mapping,
/// write the entries, set their count, set the transmission type, enable it on its predefined
/// COB-ID. receive = true for an RPDO (1400h/1600h), false for a TPDO (1800h/1A00h).
void configure_pdo(SdoClient& sdo, const PdoConfig& pdo, bool receive);

/// Send an NMT command to node (0 = all); throws CanError when the bus refuses it.
void send_nmt(can::Bus& bus, NmtCommand command, std::uint8_t node);

}  // namespace servoloop::drivers::canopen
