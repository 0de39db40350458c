#include "servoloop/can/error_frame.hpp"

#include <cerrno>
#include <cstring>

namespace servoloop::can {

std::optional<CanErrorInfo> decode_error_frame(const Frame& frame) noexcept {
  if (!frame.error || frame.fd || frame.len > kErrorFrameLength) return std::nullopt;
  std::uint8_t d[kErrorFrameLength] = {};
  std::memcpy(d, frame.data.data(), frame.len);
  CanErrorInfo e;
  e.classes = frame.id & kErrClassMask;
  e.arbitration_bit = d[0];
  e.controller = d[1];
  e.protocol_type = d[2];
  e.protocol_location = d[3];
  e.transceiver = d[4];
  e.tx_error_count = d[6];
  e.rx_error_count = d[7];
  e.has_counters = e.has(kErrCounters) || d[6] != 0 || d[7] != 0;
  return e;
}

Frame make_error_frame(std::uint32_t classes, std::span<const std::uint8_t> data) noexcept {
  Frame f = Frame::classic(classes & kErrClassMask, data);
  f.error = true;
  f.len = kErrorFrameLength;  // classic() zeroed the bytes past data
  return f;
}

namespace {

// The state a controller status byte announces; nullopt when it announces none.
std::optional<BusState> announced_state(std::uint8_t ctrl) noexcept {
  if ((ctrl & (kCtrlRxPassive | kCtrlTxPassive)) != 0) return BusState::kPassive;
  if ((ctrl & (kCtrlRxWarning | kCtrlTxWarning)) != 0) return BusState::kWarning;
  if ((ctrl & kCtrlActive) != 0) return BusState::kOk;
  return std::nullopt;
}

}  // namespace

BusHealth update_health(BusHealth h, const CanErrorInfo& e) noexcept {
  ++h.error_frames;
  h.last_error_classes = e.classes;
  h.last_controller = e.controller;
  if (e.has_counters) {
    h.tx_error_count = e.tx_error_count;
    h.rx_error_count = e.rx_error_count;
  }
  if (e.has(kErrController) && (e.controller & (kCtrlRxOverflow | kCtrlTxOverflow)) != 0) {
    ++h.controller_overflows;
  }
  if (h.state == BusState::kDown) return h;
  if (e.bus_off()) {
    if (h.state != BusState::kBusOff) ++h.bus_off_count;
    h.state = BusState::kBusOff;
    return h;
  }
  if (e.restarted()) {
    ++h.restart_count;
    h.state = BusState::kOk;
  }
  if (h.state == BusState::kBusOff || !e.has(kErrController)) return h;
  if (const auto s = announced_state(e.controller)) h.state = *s;
  return h;
}

BusHealth mark_down(BusHealth h, int err) noexcept {
  h.state = BusState::kDown;
  h.down_errno = err;
  return h;
}

BusHealth mark_reopened(BusHealth h) noexcept {
  h.state = BusState::kOk;
  h.down_errno = 0;
  h.tx_error_count = 0;
  h.rx_error_count = 0;
  ++h.reopen_count;
  return h;
}

bool is_adapter_gone(int err) noexcept { return err == ENETDOWN || err == ENODEV || err == ENXIO; }

}  // namespace servoloop::can
