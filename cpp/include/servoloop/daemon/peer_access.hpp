#pragma once
// Who may use the control socket, decided from the peer's credentials as the kernel reports them
// (SO_PEERCRED, SO_PEERGROUPS), not from the socket file's mode: the mode only decides who may
// connect, so a socket left at 0666 still serves nobody else (docs/security.md).
//   operator:   root, the daemon's own uid, and members of socket.group: every request;
//   read-only:  members of socket.read_only_group: "status" only;
//   refused:    everyone else: one error line, then the connection is closed.
#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace servoloop::daemon {

enum class Access { kRefused, kReadOnly, kOperator };

/// What the kernel says of the process at the other end of a Unix socket.
struct PeerCredentials {
  pid_t pid = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  std::vector<gid_t> groups;  ///< supplementary groups
};

/// The peer of a connected Unix socket. Throws Error when the kernel does not say.
PeerCredentials peer_credentials(int fd);

/// A group the socket grants access to, by name and by id.
struct NamedGroup {
  std::string name;
  gid_t gid = 0;
};

/// The group of this name on this system; throws Error naming the key when there is none.
NamedGroup find_group(const std::string& name, const std::string& key);

struct AccessPolicy {
  uid_t daemon_uid = 0;
  std::optional<NamedGroup> operators;  ///< socket.group
  std::optional<NamedGroup> readers;    ///< socket.read_only_group

  /// From the `[socket]` group names ("" = none), resolved on this system.
  static AccessPolicy from_names(const std::string& group, const std::string& read_only_group);
};

Access access_of(const PeerCredentials& peer, const AccessPolicy& policy);

/// Why a peer is refused, naming who is allowed ("permission denied: uid 65534 (pid 812) is not
/// root, the daemon's uid 0 or a member of socket.group 'robot'").
std::string refusal_text(const PeerCredentials& peer, const AccessPolicy& policy);

/// Why a read-only peer may not send `cmd`.
std::string read_only_text(const PeerCredentials& peer, const AccessPolicy& policy, const std::string& cmd);

}  // namespace servoloop::daemon
