#pragma once
// Conversion between servoloop::can::Frame and the kernel's can_frame / canfd_frame. Both
// kernel structs share one layout up to the data bytes, so one canfd_frame buffer holds either;
// the byte count on the wire (CAN_MTU or CANFD_MTU) says which it is.
#include <linux/can.h>

#include <cstddef>
#include <cstring>

#include "servoloop/can/frame.hpp"

namespace servoloop::can::detail {

/// Fill out from a valid frame; returns the number of bytes to write (CAN_MTU or CANFD_MTU).
inline std::size_t to_linux(const Frame& f, canfd_frame& out) noexcept {
  std::memset(&out, 0, sizeof(out));
  out.can_id = f.id | (f.extended ? CAN_EFF_FLAG : 0u) | (f.rtr && !f.fd ? CAN_RTR_FLAG : 0u);
  out.len = f.len;
  if (f.fd) {
    // CANFD_FDF marks an FD frame explicitly (kernel >= 5.14 expects it alongside CAN XL).
    out.flags = static_cast<__u8>(CANFD_FDF | (f.brs ? CANFD_BRS : 0) | (f.esi ? CANFD_ESI : 0));
  }
  if (!f.rtr) std::memcpy(out.data, f.data.data(), f.payload().size());
  return f.fd ? CANFD_MTU : CAN_MTU;
}

/// What a received kernel frame turned out to be.
enum class Decoded { kFrame, kErrorFrame, kInvalid };

/// Copy in's payload and zero the rest, so a reused slot holds no bytes of an earlier frame
/// (loggers copy it whole). len must be checked already.
inline void copy_payload(const canfd_frame& in, Frame& out) noexcept {
  out.len = in.len;
  std::memcpy(out.data.data(), in.data, in.len);
  std::memset(out.data.data() + in.len, 0, kMaxFdData - in.len);
}

/// Decode nbytes of in into out (timestamp untouched); an error frame fills out with
/// Frame::error set and the CAN_ERR_* classes as id.
inline Decoded from_linux(const canfd_frame& in, std::size_t nbytes, Frame& out) noexcept {
  const bool fd = nbytes == CANFD_MTU;
  if (!fd && nbytes != CAN_MTU) return Decoded::kInvalid;
  out.error = (in.can_id & CAN_ERR_FLAG) != 0;
  if (out.error) {  // the kernel sends them as classic frames of up to 8 bytes
    if (fd || in.len > kMaxClassicData) return Decoded::kInvalid;
    out.id = in.can_id & CAN_ERR_MASK;
    out.extended = out.rtr = out.fd = out.brs = out.esi = false;
    copy_payload(in, out);
    return Decoded::kErrorFrame;
  }
  out.extended = (in.can_id & CAN_EFF_FLAG) != 0;
  out.id = in.can_id & (out.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  out.fd = fd;
  out.rtr = !fd && (in.can_id & CAN_RTR_FLAG) != 0;
  out.brs = fd && (in.flags & CANFD_BRS) != 0;
  out.esi = fd && (in.flags & CANFD_ESI) != 0;
  out.len = in.len;
  if (fd ? !is_valid_fd_length(in.len) : in.len > kMaxClassicData) return Decoded::kInvalid;
  copy_payload(in, out);
  return Decoded::kFrame;
}

}  // namespace servoloop::can::detail
