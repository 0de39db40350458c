#include "servoloop/daemon/peer_access.hpp"

#include <grp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "servoloop/core/error.hpp"

namespace servoloop::daemon {

namespace {

// The peer's supplementary groups as they were when it connected (Linux 4.13+).
std::vector<gid_t> peer_groups(int fd) {
  std::vector<gid_t> groups(64);
  for (;;) {
    auto len = static_cast<socklen_t>(groups.size() * sizeof(gid_t));
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERGROUPS, groups.data(), &len) == 0) {
      groups.resize(len / sizeof(gid_t));
      return groups;
    }
    if (errno != ERANGE) throw Error(std::string("SO_PEERGROUPS: ") + std::strerror(errno));
    groups.resize(len / sizeof(gid_t) + 1);  // the kernel said how many there are
  }
}

bool in_group(const PeerCredentials& peer, const std::optional<NamedGroup>& group) {
  if (!group) return false;
  return peer.gid == group->gid || std::find(peer.groups.begin(), peer.groups.end(), group->gid) != peer.groups.end();
}

std::string who(const PeerCredentials& peer) {
  return "uid " + std::to_string(peer.uid) + " (pid " + std::to_string(peer.pid) + ")";
}

}  // namespace

PeerCredentials peer_credentials(int fd) {
  ucred cred{};
  socklen_t len = sizeof(cred);
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0) {
    throw Error(std::string("SO_PEERCRED: ") + std::strerror(errno));
  }
  return {cred.pid, cred.uid, cred.gid, peer_groups(fd)};
}

NamedGroup find_group(const std::string& name, const std::string& key) {
  group entry{};
  group* found = nullptr;
  std::vector<char> buf(4096);
  int e = 0;
  while ((e = ::getgrnam_r(name.c_str(), &entry, buf.data(), buf.size(), &found)) == ERANGE) buf.resize(buf.size() * 2);
  if (found == nullptr) {
    throw Error(key + " = '" + name + "': " + (e != 0 ? std::strerror(e) : "no such group on this system") +
                " (create it with `groupadd " + name + "`, or leave " + key + " out)");
  }
  return {name, found->gr_gid};
}

AccessPolicy AccessPolicy::from_names(const std::string& group, const std::string& read_only_group) {
  AccessPolicy p;
  p.daemon_uid = ::geteuid();
  if (!group.empty()) p.operators = find_group(group, "socket.group");
  if (!read_only_group.empty()) p.readers = find_group(read_only_group, "socket.read_only_group");
  return p;
}

Access access_of(const PeerCredentials& peer, const AccessPolicy& policy) {
  if (peer.uid == 0 || peer.uid == policy.daemon_uid || in_group(peer, policy.operators)) return Access::kOperator;
  if (in_group(peer, policy.readers)) return Access::kReadOnly;
  return Access::kRefused;
}

std::string refusal_text(const PeerCredentials& peer, const AccessPolicy& policy) {
  std::string allowed = "root, the daemon's uid " + std::to_string(policy.daemon_uid);
  if (policy.operators) allowed += ", members of socket.group '" + policy.operators->name + "'";
  if (policy.readers) allowed += ", members of socket.read_only_group '" + policy.readers->name + "' (status and subscribe only)";
  return "permission denied: " + who(peer) + " may not use this socket; allowed are " + allowed;
}

std::string read_only_text(const PeerCredentials& peer, const AccessPolicy& policy, const std::string& cmd) {
  return "permission denied: '" + cmd + "' needs operator access; " + who(peer) +
         " has read-only access (socket.read_only_group '" + (policy.readers ? policy.readers->name : std::string()) +
         "') and may only send 'status' and 'subscribe'";
}

}  // namespace servoloop::daemon
