// share/eds/servoloop-sim-cia402.eds against the simulated drive's object dictionary, read over
// SDO in lockstep: every EDS entry exists with the EDS's length, const/rw defaults are the
// drive's values, read-only entries refuse writes with 0x06010002 and rw ones accept them, and
// the drive has no entry the EDS does not describe. (tests/vcan/test_cia402_canopen.py also loads
// the EDS into the Python canopen library.)
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <string>

#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/sim/simulated_cia402_drive.hpp"

using servoloop::ProtocolError;
using servoloop::can::Frame;
using servoloop::can::VirtualBus;
using servoloop::can::VirtualBusHub;
using servoloop::sim::SimulatedCia402Drive;

namespace {

constexpr std::uint8_t kNode = 9;

struct EdsEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::map<std::string, std::string> keys;
};

/// The VAR entries of an EDS: [XXXX] with ObjectType 0x7, and every [XXXXsubY].
std::vector<EdsEntry> read_eds(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<EdsEntry> entries;
  std::map<std::string, std::map<std::string, std::string>> sections;
  std::vector<std::string> order;
  std::string line, section;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == ';') continue;
    if (line[0] == '[') {
      section = line.substr(1, line.find(']') - 1);
      order.push_back(section);
      continue;
    }
    const auto eq = line.find('=');
    if (eq != std::string::npos) sections[section][line.substr(0, eq)] = line.substr(eq + 1);
  }
  for (const auto& name : order) {
    const bool sub = name.size() > 7 && name.substr(4, 3) == "sub";
    const bool top = name.size() == 4 && std::isxdigit(static_cast<unsigned char>(name[0]));
    if (!sub && !top) continue;
    const auto& keys = sections[name];
    if (top && keys.at("ObjectType") != "0x7") continue;  // records: their subs are the entries
    EdsEntry e;
    e.index = static_cast<std::uint16_t>(std::stoul(name.substr(0, 4), nullptr, 16));
    e.subindex = sub ? static_cast<std::uint8_t>(std::stoul(name.substr(7), nullptr, 16)) : 0;
    e.keys = keys;
    entries.push_back(e);
  }
  return entries;
}

std::uint32_t eds_number(std::string v) {
  std::uint32_t base = 0;
  if (v.rfind("$NODEID+", 0) == 0) {
    base = kNode;
    v = v.substr(8);
  }
  return base + static_cast<std::uint32_t>(std::stoul(v, nullptr, 0));
}

std::size_t type_bytes(const std::string& t) {
  const auto code = std::stoul(t, nullptr, 0);
  switch (code) {
    case 0x2: case 0x5: return 1;
    case 0x3: case 0x6: return 2;
    case 0x4: case 0x7: return 4;
    default: return 0;  // strings
  }
}

}  // namespace

TEST(SimulatedCia402Eds, DescribesTheObjectDictionaryExactly) {
  const auto entries = read_eds(std::string(SERVOLOOP_TEST_DATA) + "/../../share/eds/servoloop-sim-cia402.eds");
  ASSERT_GT(entries.size(), 100u);
  VirtualBusHub hub;
  VirtualBus master{hub};
  VirtualBus drive_bus{hub};
  servoloop::sim::SimulatedCia402DriveParams p;
  p.node_id = kNode;
  servoloop::sim::DcMotorParams m;
  SimulatedCia402Drive sim(p, m);
  std::array<Frame, 8> out{};
  sim.step(1e-4, 100'000, out);  // boot-up
  servoloop::drivers::canopen::SdoClientParams cp;
  cp.poll = [&] {
    std::array<Frame, 8> rx{};
    const std::size_t n = drive_bus.receive(rx);
    for (std::size_t i = 0; i < n; ++i) {
      const auto r = sim.handle(rx[i], 0, out);
      for (std::size_t k = 0; k < r.replies; ++k) drive_bus.send(out[k]);
    }
  };
  servoloop::drivers::canopen::SdoClient sdo(master, kNode, cp);
  for (const auto& e : entries) {
    const std::string where = servoloop::drivers::canopen::object_name(e.index, e.subindex);
    const std::string access = e.keys.at("AccessType");
    const std::size_t width = type_bytes(e.keys.at("DataType"));
    const auto bytes = sdo.upload(e.index, e.subindex);
    if (width == 0) {
      if (access == "const") {
        EXPECT_EQ(std::string(bytes.begin(), bytes.end()), e.keys.at("DefaultValue")) << where;
      }
      continue;
    }
    ASSERT_EQ(bytes.size(), width) << where;
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < width; ++i) v |= std::uint32_t{bytes[i]} << (8 * i);
    const std::uint32_t mask = width == 4 ? 0xFFFFFFFFU : (1U << (8 * width)) - 1U;
    if (access != "ro") {
      EXPECT_EQ(v, eds_number(e.keys.at("DefaultValue")) & mask) << where;
    }
    try {
      sdo.download(e.index, e.subindex, bytes);
      EXPECT_EQ(access, "rw") << where << " accepted a write";
    } catch (const ProtocolError& err) {
      const bool read_only = std::string(err.what()).find("0x06010002") != std::string::npos;
      EXPECT_EQ(read_only, access != "rw") << where << ": " << err.what();
    }
  }
  EXPECT_EQ(sim.object_count(), entries.size());
}
