// servoloop._core CAN types: Frame, Filter, SendStatus, the Bus base class and its two
// implementations SocketCanBus (Linux SocketCAN) and VirtualBus (in-process, lockstep).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "bind.hpp"
#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"
#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/time.hpp"

namespace py = pybind11;

namespace servoloop::bindings {
namespace {

using can::Bus;
using can::BusCounters;
using can::Filter;
using can::Frame;
using can::SendStatus;

/// Any bytes-like object (bytes, bytearray, memoryview, list of ints) as a std::string.
std::string to_bytes(const py::object& data) {
  return py::bytes(py::module_::import("builtins").attr("bytes")(data)).cast<std::string>();
}

void set_data(Frame& f, const py::object& data, std::optional<int> len) {
  const std::string bytes = to_bytes(data);
  const int n = len.value_or(static_cast<int>(bytes.size()));
  if (bytes.size() > can::kMaxFdData || n < static_cast<int>(bytes.size()) ||
      n > static_cast<int>(can::kMaxFdData)) {
    throw ArgumentError("Frame data has " + std::to_string(bytes.size()) + " bytes and len " +
                          std::to_string(n) + "; need len(data) <= len <= 64");
  }
  f.data.fill(0);
  std::copy(bytes.begin(), bytes.end(), f.data.begin());
  f.len = static_cast<std::uint8_t>(n);
}

py::bytes payload(const Frame& f) {
  if (f.rtr) return py::bytes();  // a remote frame carries no data, only a requested length
  const auto p = f.payload();
  return py::bytes(reinterpret_cast<const char*>(p.data()), p.size());
}

std::string hex_id(std::uint32_t id) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%X", id);
  return buf;
}

std::string frame_repr(const Frame& f) {
  std::string s = "Frame(id=" + hex_id(f.id);
  if (f.rtr) {
    s += ", rtr=True, len=" + std::to_string(f.len);
  } else {
    s += ", data=" + py::repr(payload(f)).cast<std::string>();
  }
  if (f.extended) s += ", extended=True";
  if (f.fd) s += ", fd=True";
  if (f.brs) s += ", brs=True";
  if (f.esi) s += ", esi=True";
  if (f.timestamp_ns != 0) s += ", timestamp_ns=" + std::to_string(f.timestamp_ns);
  return s + ")";
}

py::dict counters_dict(const BusCounters& c) {
  py::dict d;
  d["tx_frames"] = c.tx_frames;
  d["rx_frames"] = c.rx_frames;
  d["tx_would_block"] = c.tx_would_block;
  d["tx_invalid"] = c.tx_invalid;
  d["tx_errors"] = c.tx_errors;
  d["rx_errors"] = c.rx_errors;
  d["rx_invalid"] = c.rx_invalid;
  d["rx_overflow"] = c.rx_overflow;
  d["rx_error_frames"] = c.rx_error_frames;
  return d;
}

std::vector<Filter> filter_list(const std::optional<std::vector<Filter>>& filters) {
  return filters.value_or(std::vector<Filter>{});
}

void bind_frame(py::module_& m) {
  py::class_<Frame>(m, "Frame", "A CAN frame: classic (<= 8 bytes) or CAN FD (<= 64 bytes).")
      .def(py::init([](std::uint32_t id, const py::object& data, bool extended, bool rtr, bool fd,
                       bool brs, bool esi, std::optional<int> len, std::int64_t timestamp_ns) {
             Frame f;
             f.id = id;
             f.extended = extended;
             f.rtr = rtr;
             f.fd = fd;
             f.brs = brs;
             f.esi = esi;
             f.timestamp_ns = timestamp_ns;
             set_data(f, data, len);
             return f;
           }),
           py::arg("id") = 0, py::arg("data") = py::bytes(), py::kw_only(),
           py::arg("extended") = false, py::arg("rtr") = false, py::arg("fd") = false,
           py::arg("brs") = false, py::arg("esi") = false, py::arg("len") = py::none(),
           py::arg("timestamp_ns") = 0,
           "Frame(id, data=b'', *, extended, rtr, fd, brs, esi, len=len(data), timestamp_ns).\n"
           "len defaults to len(data); for an RTR frame give the requested length as len.\n"
           "Not checked here: is_valid() says whether a bus would carry it.")
      .def_readwrite("id", &Frame::id, "11-bit or 29-bit identifier (no flag bits)")
      .def_property(
          "data", &payload, [](Frame& f, const py::object& d) { set_data(f, d, std::nullopt); },
          "payload bytes (len of them; empty for RTR); setting it sets len")
      .def_property(
          "len", [](const Frame& f) { return f.len; },
          [](Frame& f, int n) {
            if (n < 0 || n > static_cast<int>(can::kMaxFdData)) throw ArgumentError("len must be 0..64");
            f.len = static_cast<std::uint8_t>(n);
          },
          "data length [bytes]; for RTR the requested length")
      .def_readwrite("extended", &Frame::extended, "29-bit identifier")
      .def_readwrite("rtr", &Frame::rtr, "remote transmission request (classic only)")
      .def_readwrite("fd", &Frame::fd, "CAN FD frame")
      .def_readwrite("brs", &Frame::brs, "CAN FD bit-rate switch")
      .def_readwrite("esi", &Frame::esi, "CAN FD error state indicator")
      .def_readwrite("timestamp_ns", &Frame::timestamp_ns,
                     "receive time [ns since the epoch, CLOCK_REALTIME]; 0 if unknown")
      .def("is_valid", &Frame::is_valid, "True when id, len and flags form a frame a bus can carry")
      .def("__repr__", &frame_repr)
      .def(
          "__eq__", [](const Frame& a, const Frame& b) { return a == b; }, py::is_operator(),
          py::arg("other"), "equal in everything that travels on the wire (not timestamps)")
      .def(
          "__ne__", [](const Frame& a, const Frame& b) { return !(a == b); }, py::is_operator(),
          py::arg("other"));
}

void bind_filter(py::module_& m) {
  py::class_<Filter>(m, "Filter",
                     "Acceptance filter: passes frames of the same id format whose\n"
                     "(id & mask) == (filter.id & mask). Data and RTR frames both pass.")
      .def(py::init([](std::uint32_t id, std::uint32_t mask, bool extended) {
             return Filter{id, mask, extended};
           }),
           py::arg("id"), py::arg("mask") = can::kMaxExtendedId, py::arg("extended") = false,
           "Filter(id, mask=0x1FFFFFFF (exact match), extended=False)")
      .def_readwrite("id", &Filter::id, "identifier to match")
      .def_readwrite("mask", &Filter::mask, "bits of the identifier that must match")
      .def_readwrite("extended", &Filter::extended, "match 29-bit frames (else 11-bit)")
      .def("matches", &Filter::matches, py::arg("frame"), "True when frame passes this filter")
      .def("__repr__", [](const Filter& f) {
        return "Filter(id=" + hex_id(f.id) + ", mask=" + hex_id(f.mask) +
               (f.extended ? ", extended=True)" : ")");
      });
}

void bind_bus(py::module_& m) {
  py::enum_<SendStatus>(m, "SendStatus", "Outcome of a non-blocking send")
      .value("ok", SendStatus::kOk, "queued for transmission")
      .value("would_block", SendStatus::kWouldBlock, "queue full: nothing sent, try again later")
      .value("invalid", SendStatus::kInvalid, "frame not valid for this bus (e.g. FD on classic)")
      .value("error", SendStatus::kError, "bus down or closed, or another socket error");

  py::class_<Bus>(m, "Bus", "A CAN bus: non-blocking send/receive (SocketCanBus, VirtualBus)")
      .def("send", &Bus::send, py::arg("frame"), "Queue one frame; returns a SendStatus")
      .def(
          "send_batch",
          [](Bus& bus, const std::vector<Frame>& frames) { return bus.send_batch(frames); },
          py::arg("frames"), "Queue frames in order; returns how many were queued before a failure")
      .def(
          "receive",
          [](Bus& bus, std::size_t max_frames) {
            std::vector<Frame> out(max_frames);
            out.resize(bus.receive(out));
            return out;
          },
          py::arg("max_frames") = 64, "Frames waiting now (at most max_frames); never blocks")
      .def(
          "wait_readable",
          [](Bus& bus, double timeout_s) {
            if (std::isnan(timeout_s)) throw ArgumentError("timeout_s is NaN");
            constexpr double kForever_s = 1e9;  // beyond this (or negative) wait without limit
            const auto ns = timeout_s < 0 || timeout_s > kForever_s
                                ? std::int64_t{-1}
                                : static_cast<std::int64_t>(timeout_s * kNsPerSec);
            py::gil_scoped_release release;
            return bus.wait_readable(ns);
          },
          py::arg("timeout_s"),
          "Block up to timeout_s [s] (negative: forever) until a frame waits; True if one does")
      .def(
          "counters", [](const Bus& bus) { return counters_dict(bus.counters()); },
          "dict of counters since the bus was opened (tx_frames, rx_overflow, ...)")
      .def_property_readonly("last_error", &Bus::last_error,
                             "errno of the last failed operation (0 if none)");
}

void bind_socketcan(py::module_& m) {
  using can::SocketCanBus;
  py::class_<SocketCanBus, Bus>(m, "SocketCanBus",
                                "A CAN_RAW socket on a Linux SocketCAN interface (can0, vcan0)")
      .def(py::init([](const std::string& interface, bool fd,
                       const std::optional<std::vector<Filter>>& filters, bool receive_own,
                       bool loopback, int rcvbuf_bytes, int sndbuf_bytes, bool timestamps,
                       std::size_t max_batch) {
             return std::make_unique<SocketCanBus>(
                 interface, can::SocketCanOptions{fd, filter_list(filters), receive_own, loopback,
                                                  rcvbuf_bytes, sndbuf_bytes, timestamps, max_batch});
           }),
           py::arg("interface"), py::arg("fd") = false, py::arg("filters") = py::none(),
           py::arg("receive_own") = false, py::arg("loopback") = true, py::arg("rcvbuf_bytes") = 0,
           py::arg("sndbuf_bytes") = 0, py::arg("timestamps") = true, py::arg("max_batch") = 64,
           "Open interface; raises CanError saying what is wrong and how to fix it.\n"
           "fd: CAN FD (MTU 72); filters: list of Filter (None: everything); receive_own: see\n"
           "our own frames; loopback: other local sockets see them; rcvbuf_bytes/sndbuf_bytes:\n"
           "socket buffers [bytes] (0: default); timestamps: kernel receive times;\n"
           "max_batch: frames per recvmmsg/sendmmsg call.")
      .def_property_readonly("interface", &SocketCanBus::interface, "interface name")
      .def_property_readonly("is_fd", &SocketCanBus::is_fd, "True when opened with fd=True")
      .def_property_readonly("is_open", &SocketCanBus::is_open, "False after close()")
      .def("fileno", &SocketCanBus::fd, "socket file descriptor, for select/poll (-1 if closed)")
      .def("close", &SocketCanBus::close, "Close the socket (idempotent)")
      .def("__enter__", [](SocketCanBus& b) -> SocketCanBus& { return b; })
      .def(
          "__exit__", [](SocketCanBus& b, const py::args&) { b.close(); },
          "close the socket");
}

void bind_virtual(py::module_& m) {
  using can::VirtualBus;
  using can::VirtualBusHub;
  py::class_<VirtualBusHub>(m, "VirtualBusHub",
                            "In-process CAN medium for lockstep simulation (single thread)")
      .def(py::init<std::size_t>(), py::arg("queue_capacity") = 256,
           "Each endpoint's receive queue holds queue_capacity frames")
      .def_property_readonly("queue_capacity", &VirtualBusHub::queue_capacity,
                             "receive-queue capacity of every endpoint [frames]")
      .def_property_readonly("endpoint_count", &VirtualBusHub::endpoint_count,
                             "endpoints attached now")
      .def_property("time_ns", &VirtualBusHub::time_ns, &VirtualBusHub::set_time_ns,
                    "simulated time stamped into delivered frames [ns]");

  py::class_<VirtualBus, Bus>(m, "VirtualBus",
                              "An endpoint on a VirtualBusHub: frames it sends reach all others")
      .def(py::init([](VirtualBusHub& hub, bool fd, const std::optional<std::vector<Filter>>& filters,
                       bool receive_own) {
             return std::make_unique<VirtualBus>(
                 hub, can::VirtualBusOptions{fd, filter_list(filters), receive_own});
           }),
           py::arg("hub"), py::arg("fd") = false, py::arg("filters") = py::none(),
           py::arg("receive_own") = false,
           "Attach to hub. fd: send/receive CAN FD; filters: list of Filter (None: everything);\n"
           "receive_own: also receive our own frames")
      .def_property_readonly("pending", &VirtualBus::pending, "frames waiting in our queue")
      .def_property_readonly("is_fd", &VirtualBus::is_fd, "True when attached with fd=True");
}

}  // namespace

void bind_can(py::module_& m) {
  bind_frame(m);
  bind_filter(m);
  bind_bus(m);
  bind_socketcan(m);
  bind_virtual(m);
}

}  // namespace servoloop::bindings
