#pragma once
// A CAN frame: classic (<= 8 data bytes) or CAN FD (<= 64), standard (11-bit) or extended
// (29-bit) identifier, RTR for classic frames. Fixed-size, trivially copyable: it lives in
// preallocated buffers on the real-time path.
#include <array>
#include <cstdint>
#include <cstring>
#include <span>

namespace servoloop::can {

inline constexpr std::uint32_t kMaxStandardId = 0x7FF;
inline constexpr std::uint32_t kMaxExtendedId = 0x1FFFFFFF;
inline constexpr std::size_t kMaxClassicData = 8;
inline constexpr std::size_t kMaxFdData = 64;

/// Valid CAN FD payload lengths are 0..8, 12, 16, 20, 24, 32, 48, 64.
constexpr bool is_valid_fd_length(std::size_t n) noexcept {
  return n <= 8 || n == 12 || n == 16 || n == 20 || n == 24 || n == 32 || n == 48 || n == 64;
}

struct Frame {
  std::uint32_t id = 0;             ///< 11-bit or 29-bit identifier (no flag bits)
  bool extended = false;            ///< 29-bit identifier
  bool rtr = false;                 ///< remote transmission request (classic only)
  bool fd = false;                  ///< CAN FD frame
  bool brs = false;                 ///< FD bit-rate switch
  bool esi = false;                 ///< FD error state indicator (set by a receiving controller)
  bool error = false;               ///< CAN error frame: id holds CAN_ERR_* class bits (see error_frame.hpp)
  std::uint8_t len = 0;             ///< data length [bytes]; for RTR the requested length
  std::int64_t timestamp_ns = 0;    ///< receive time [ns, CLOCK_REALTIME from the kernel]; 0 if unknown
  std::array<std::uint8_t, kMaxFdData> data{};

  /// The len data bytes (clamped to the buffer, so an invalid len never reads past it).
  std::span<const std::uint8_t> payload() const noexcept {
    return {data.data(), len < kMaxFdData ? len : kMaxFdData};
  }

  /// True when id, length and flags form a frame the bus can carry.
  constexpr bool is_valid() const noexcept {
    if (error) return false;  // error frames come from the controller; nobody sends them
    if (id > (extended ? kMaxExtendedId : kMaxStandardId)) return false;
    if (fd) return !rtr && is_valid_fd_length(len);
    return len <= kMaxClassicData && !brs && !esi;
  }

  /// Classic data frame with the given bytes (copied; at most 8).
  static Frame classic(std::uint32_t id, std::span<const std::uint8_t> bytes, bool extended = false) noexcept {
    Frame f;
    f.id = id;
    f.extended = extended;
    f.len = static_cast<std::uint8_t>(bytes.size() < kMaxClassicData ? bytes.size() : kMaxClassicData);
    if (f.len > 0) std::memcpy(f.data.data(), bytes.data(), f.len);  // an empty span may hold nullptr
    return f;
  }

  /// CAN FD data frame with the given bytes (copied; at most 64). Valid only when bytes.size()
  /// is a CAN FD length (is_valid_fd_length); brs asks for the faster data phase.
  static Frame canfd(std::uint32_t id, std::span<const std::uint8_t> bytes, bool extended = false,
                     bool brs = false) noexcept {
    Frame f;
    f.id = id;
    f.extended = extended;
    f.fd = true;
    f.brs = brs;
    f.len = static_cast<std::uint8_t>(bytes.size() < kMaxFdData ? bytes.size() : kMaxFdData);
    if (f.len > 0) std::memcpy(f.data.data(), bytes.data(), f.len);  // an empty span may hold nullptr
    return f;
  }

  /// Equal in everything that travels on the wire (timestamps ignored).
  friend bool operator==(const Frame& a, const Frame& b) noexcept {
    return a.id == b.id && a.extended == b.extended && a.rtr == b.rtr && a.fd == b.fd &&
           a.brs == b.brs && a.error == b.error && a.len == b.len &&
           (a.rtr || std::memcmp(a.data.data(), b.data.data(), a.payload().size()) == 0);
  }
};

}  // namespace servoloop::can
