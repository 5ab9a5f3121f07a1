#pragma once
// CurveZMQ key files, as `coupler keygen DIR NAME...` writes them and [coupling.security] names them.
//
// A key file is text: comment lines starting with '#', then exactly one line holding the key as 40 Z85
// characters (ZeroMQ's text form of a 32-byte Curve25519 key):
//   # CurveZMQ public key of 'dem' (Z85), written by `coupler keygen`
//   rq:rM>}U?@Lns47E1%kR.o@n%FcmmsL/@{H8]yf7
// DIR/<name>.public (mode 0644) is the key the coupler authorizes; DIR/<name>.secret (mode 0600, never to leave
// its host) is what the process named <name> presents. The secret file holds only the secret key: the public
// key is derived from it (zmq_curve_public).

#include <string>
#include <vector>

namespace cosim {

enum class CurveKeyKind { public_key, secret };

/// The key in `file`, validated (40 Z85 characters). `origin` says which configuration key named the file (for
/// messages). A secret key file must not be readable by group or others. Throws ConfigError otherwise, naming
/// the file, the origin and the fix.
std::string read_curve_key(const std::string& file, CurveKeyKind kind, const std::string& origin);

/// Writes a fresh key pair for the coupler and for each of `names` into `directory` (created, mode 0700, if
/// needed): <name>.public and <name>.secret (mode 0600). Refuses to overwrite an existing key file and to
/// use an invalid or repeated name. Returns the files written, in order.
std::vector<std::string> write_curve_keys(const std::string& directory, const std::vector<std::string>& names);

}  // namespace cosim
