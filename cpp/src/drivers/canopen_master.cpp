#include "servoloop/drivers/canopen_master.hpp"

#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::drivers::canopen {

namespace {
constexpr std::uint16_t kRpdoCommBase = 0x1400;
constexpr std::uint16_t kRpdoMapBase = 0x1600;
constexpr std::uint16_t kTpdoCommBase = 0x1800;
constexpr std::uint16_t kTpdoMapBase = 0x1A00;
}  // namespace

void validate(const PdoConfig& pdo, std::uint8_t node_id, bool receive) {
  const std::string who = "canopen node " + std::to_string(node_id) + (receive ? " RPDO" : " TPDO") +
                          std::to_string(pdo.number);
  if (pdo.number < 1 || pdo.number > kMaxPdos) {
    throw ConfigError(who + ": PDO number out of range (accepted: 1..4, the predefined COB-IDs)");
  }
  if (pdo.mapping.count == 0 || !pdo.mapping.is_valid()) {
    throw ConfigError(who + ": mapping must have 1..8 entries of 8, 16 or 32 bits, at most 8 bytes in all");
  }
  const auto t = pdo.transmission_type;
  if (!((t >= 1 && t <= 240) || t == 254 || t == 255)) {
    throw ConfigError(who + ": transmission type " + std::to_string(t) +
                      " not supported (accepted: 1..240 synchronous, 254, 255 event driven)");
  }
}

void configure_pdo(SdoClient& sdo, const PdoConfig& pdo, bool receive) {
  validate(pdo, sdo.node_id(), receive);
  const auto offset = static_cast<std::uint16_t>(pdo.number - 1);
  const auto comm = static_cast<std::uint16_t>((receive ? kRpdoCommBase : kTpdoCommBase) + offset);
  const auto map = static_cast<std::uint16_t>((receive ? kRpdoMapBase : kTpdoMapBase) + offset);
  const std::uint32_t cob_id =
      receive ? rpdo_cob_id(pdo.number, sdo.node_id()) : tpdo_cob_id(pdo.number, sdo.node_id());
  // CiA 301 7.5.2.35: the mapping may only change while the PDO is invalid and sub 0 is 0.
  sdo.write<std::uint32_t>(comm, 1, cob_id | kCobIdInvalid);
  sdo.write<std::uint8_t>(map, 0, 0);
  for (std::uint8_t i = 0; i < pdo.mapping.count; ++i) {
    sdo.write<std::uint32_t>(map, static_cast<std::uint8_t>(i + 1), encode_map_entry(pdo.mapping.entries[i]));
  }
  sdo.write<std::uint8_t>(map, 0, pdo.mapping.count);
  sdo.write<std::uint8_t>(comm, 2, pdo.transmission_type);
  sdo.write<std::uint32_t>(comm, 1, cob_id);
}

void send_nmt(can::Bus& bus, NmtCommand command, std::uint8_t node) {
  can::Frame f;
  encode_nmt(command, node, f);
  if (bus.send(f) != can::SendStatus::kOk) {
    throw CanError("canopen: NMT " + std::string(nmt_command_name(command)) + " to node " + std::to_string(node) +
                   " could not be sent (bus error " + std::to_string(bus.last_error()) + ")");
  }
}

}  // namespace servoloop::drivers::canopen
