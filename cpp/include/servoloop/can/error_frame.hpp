#pragma once
// CAN error frames (linux/can/error.h) as a pure codec: what a controller reported, and how
// that changes a bus's health. SocketCAN delivers them on a CAN_RAW socket that asked for them
// (CAN_RAW_ERR_FILTER); the bus decodes them into Bus::health() and never hands them on.
// The constants repeat the kernel's values so that this header needs no Linux header; the
// tests check them against linux/can/error.h.
#include <cstdint>
#include <optional>
#include <span>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::can {

// Error classes: bits of an error frame's id (CAN_ERR_*).
inline constexpr std::uint32_t kErrTxTimeout = 0x001;       ///< TX timeout (by the netdevice driver)
inline constexpr std::uint32_t kErrLostArbitration = 0x002;  ///< lost arbitration, bit in data[0]
inline constexpr std::uint32_t kErrController = 0x004;      ///< controller problems, data[1]
inline constexpr std::uint32_t kErrProtocol = 0x008;        ///< protocol violation, data[2..3]
inline constexpr std::uint32_t kErrTransceiver = 0x010;     ///< transceiver status, data[4]
inline constexpr std::uint32_t kErrAck = 0x020;             ///< no ACK on transmission
inline constexpr std::uint32_t kErrBusOff = 0x040;          ///< bus off
inline constexpr std::uint32_t kErrBusError = 0x080;        ///< bus error (may flood)
inline constexpr std::uint32_t kErrRestarted = 0x100;       ///< controller restarted
inline constexpr std::uint32_t kErrCounters = 0x200;        ///< TEC/REC valid in data[6..7]
inline constexpr std::uint32_t kErrClassMask = 0x1FFFFFFF;  ///< CAN_ERR_MASK: every class bit

// Controller status bits (data[1] with kErrController, CAN_ERR_CRTL_*).
inline constexpr std::uint8_t kCtrlRxOverflow = 0x01;  ///< controller RX buffer overflow
inline constexpr std::uint8_t kCtrlTxOverflow = 0x02;  ///< controller TX buffer overflow
inline constexpr std::uint8_t kCtrlRxWarning = 0x04;   ///< REC reached the warning level
inline constexpr std::uint8_t kCtrlTxWarning = 0x08;   ///< TEC reached the warning level
inline constexpr std::uint8_t kCtrlRxPassive = 0x10;   ///< REC reached error passive
inline constexpr std::uint8_t kCtrlTxPassive = 0x20;   ///< TEC reached error passive
inline constexpr std::uint8_t kCtrlActive = 0x40;      ///< recovered to error active

/// Payload length of every kernel error frame (CAN_ERR_DLC) [bytes].
inline constexpr std::uint8_t kErrorFrameLength = 8;

/// One decoded error frame.
struct CanErrorInfo {
  std::uint32_t classes = 0;           ///< kErr* bits
  std::uint8_t arbitration_bit = 0;    ///< data[0]: bit where arbitration was lost (0 = unspecified)
  std::uint8_t controller = 0;         ///< data[1]: kCtrl* bits
  std::uint8_t protocol_type = 0;      ///< data[2]: CAN_ERR_PROT_* type bits
  std::uint8_t protocol_location = 0;  ///< data[3]: CAN_ERR_PROT_LOC_* code
  std::uint8_t transceiver = 0;        ///< data[4]: CAN_ERR_TRX_* code
  std::uint8_t tx_error_count = 0;     ///< data[6]: TEC
  std::uint8_t rx_error_count = 0;     ///< data[7]: REC
  /// TEC/REC carry news: kErrCounters is set, or (older kernels, which fill them without the
  /// flag) either is non-zero.
  bool has_counters = false;

  bool has(std::uint32_t error_class) const noexcept { return (classes & error_class) != 0; }
  bool bus_off() const noexcept { return has(kErrBusOff); }
  bool restarted() const noexcept { return has(kErrRestarted); }
};

/// Decode an error frame (Frame::error set, len <= 8; bytes past len read as 0). nullopt for a
/// data frame or an impossible length.
std::optional<CanErrorInfo> decode_error_frame(const Frame& frame) noexcept;

/// Build the error frame a controller would send: classes in the id, data zero-padded to 8.
Frame make_error_frame(std::uint32_t classes, std::span<const std::uint8_t> data = {}) noexcept;

/// Health after one more error frame. Bus-off holds until a restart is reported; kDown holds
/// whatever arrives (only a reopen ends it); otherwise controller reports set the state (passive
/// over warning over active). Counters and "last" fields are always updated.
BusHealth update_health(BusHealth health, const CanErrorInfo& error) noexcept;

/// Health after a socket error that means the adapter is gone (errno err).
BusHealth mark_down(BusHealth health, int err) noexcept;

/// Health after a successful reopen: state ok, error counters 0, running totals kept.
BusHealth mark_reopened(BusHealth health) noexcept;

/// True for the errno values that mean the interface is down or gone (ENETDOWN, ENODEV, ENXIO).
bool is_adapter_gone(int err) noexcept;

}  // namespace servoloop::can
