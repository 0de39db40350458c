#include "servoloop/can/bus_load.hpp"

namespace servoloop::can {

namespace {

// The most stuff bits `bits` stuffed bits can need: one per four after the first (Davis 2007).
int worst_stuff_bits(int bits) { return bits > 0 ? (bits - 1) / 4 : 0; }

constexpr int kTail = 2 + 7 + 3;  // ACK slot and delimiter, end of frame, interframe space

FrameBits classic_bits(const FrameShape& s, bool worst) {
  // Stuffed: SOF, identifier (11, or 11 + SRR + IDE + 18), RTR, IDE / r1, r0, DLC, data, CRC 15.
  const int stuffed = (s.extended ? 54 : 34) + 8 * s.len;
  return {stuffed + (worst ? worst_stuff_bits(stuffed) : 0) + 1 /* CRC delimiter */ + kTail, 0};
}

FrameBits fd_bits(const FrameShape& s, bool worst) {
  // Arbitration phase: SOF, identifier (and SRR, IDE, extension), RRS, FDF, res, BRS.
  const int arbitration = s.extended ? 36 : 17;
  // Data phase: ESI, DLC, data, stuff count (3 bits and parity), CRC, CRC delimiter; the CRC
  // field has a fixed stuff bit before the stuff count and after every fourth bit.
  const int crc = s.len > 16 ? 21 : 17;
  const int dynamic = arbitration + 1 + 4 + 8 * s.len;  // stuffed the classic way, SOF to data
  const int fixed_stuff = 2 + crc / 4;
  const int arbitration_stuff = worst ? worst_stuff_bits(arbitration) : 0;
  const int data_stuff = worst ? worst_stuff_bits(dynamic) - arbitration_stuff : 0;
  const int data_phase = 1 + 4 + 8 * s.len + data_stuff + 4 + crc + fixed_stuff + 1;
  const int nominal = arbitration + arbitration_stuff + kTail;
  return s.brs ? FrameBits{nominal, data_phase} : FrameBits{nominal + data_phase, 0};
}

}  // namespace

FrameBits frame_bits(const FrameShape& shape, bool worst_case) {
  return shape.fd ? fd_bits(shape, worst_case) : classic_bits(shape, worst_case);
}

double frame_time_s(const FrameShape& shape, const BitRates& rates, bool worst_case) {
  const FrameBits b = frame_bits(shape, worst_case);
  return b.nominal / rates.bitrate + (b.data > 0 ? b.data / rates.data_bitrate : 0.0);
}

BusLoad bus_load(const std::vector<PlannedFrame>& frames, const BitRates& rates, double rate_hz) {
  BusLoad load;
  for (const PlannedFrame& f : frames) {
    const double per_cycle = f.per_cycle + f.per_second / rate_hz;
    load.cycle_time_nominal_s += per_cycle * frame_time_s(f.shape, rates, false);
    load.cycle_time_worst_s += per_cycle * frame_time_s(f.shape, rates, true);
  }
  load.load_nominal = load.cycle_time_nominal_s * rate_hz;
  load.load_worst = load.cycle_time_worst_s * rate_hz;
  return load;
}

}  // namespace servoloop::can
