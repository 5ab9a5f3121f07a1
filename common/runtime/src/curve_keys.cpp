#include "cosim/runtime/curve_keys.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "cosim/common/config.hpp"
#include "cosim/runtime/protocol.hpp"
#include "cosim/runtime/transport.hpp"

namespace cosim {

namespace {

const char* kind_name(CurveKeyKind kind) { return kind == CurveKeyKind::secret ? "secret" : "public"; }

std::string trimmed(const std::string& line) {
  const std::size_t begin = line.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  const std::size_t end = line.find_last_not_of(" \t\r");
  return line.substr(begin, end - begin + 1);
}

const char* const kKeygenHint =
    "generate keys with `coupler keygen DIR NAME...` (the participants' names; "
    "docs/PROTOCOL.md, section 5)";

// Creates `file` with `mode` (O_EXCL: never overwrites) and writes `text`.
void write_new_file(const std::string& file, const std::string& text, mode_t mode) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
  if (fd < 0) throw Error("cannot create " + file + ": " + std::strerror(errno));
  const bool written = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  const bool permissions = ::fchmod(fd, mode) == 0;  // exactly `mode`, whatever the umask
  const bool closed = ::close(fd) == 0;
  if (!written || !permissions || !closed) throw Error("cannot write " + file + ": " + std::strerror(errno));
}

std::string key_file_text(const std::string& name, CurveKeyKind kind, const std::string& key) {
  return std::string("# CurveZMQ ") + kind_name(kind) + " key of '" + name + "' (Z85), written by `coupler keygen`" +
         (kind == CurveKeyKind::secret ? "; keep it on its host, mode 0600" : "") + "\n" + key + "\n";
}

}  // namespace

std::string read_curve_key(const std::string& file, CurveKeyKind kind, const std::string& origin) {
  const std::string context = file + " (" + origin + ")";
  struct stat status {};
  if (::stat(file.c_str(), &status) != 0) {
    throw ConfigError(context + ": cannot read the CurveZMQ " + kind_name(kind) + " key: " + std::strerror(errno) +
                      "; " + kKeygenHint);
  }
  if (!S_ISREG(status.st_mode)) throw ConfigError(context + ": not a regular file");
  if (kind == CurveKeyKind::secret && (status.st_mode & 077) != 0) {
    std::ostringstream mode;
    mode << std::oct << (status.st_mode & 0777);
    throw ConfigError(context + ": a secret key readable by group or others (mode 0" + mode.str() +
                      ") is refused: chmod 600 " + file);
  }
  std::ifstream in(file);
  if (!in) throw ConfigError(context + ": cannot open: " + std::strerror(errno));
  std::vector<std::string> lines;
  bool marked_secret = false;
  for (std::string line; std::getline(in, line);) {
    const std::string text = trimmed(line);
    if (text.empty()) continue;
    if (text[0] == '#') {
      marked_secret = marked_secret || text.find("CurveZMQ secret key") != std::string::npos;
      continue;
    }
    lines.push_back(text);
  }
  if (kind == CurveKeyKind::public_key && marked_secret) {
    throw ConfigError(context + ": this is a secret key file; name the matching .public file here");
  }
  // Never echo the content: it may be a secret key.
  if (lines.size() != 1 || !transport::is_curve_key(lines[0])) {
    throw ConfigError(
        context + ": expected one line of 40 Z85 characters (a CurveZMQ " + kind_name(kind) + " key), found " +
        (lines.empty() ? std::string("none")
                       : std::to_string(lines.size()) + " line(s), the first of " + std::to_string(lines[0].size()) +
                             " characters" + (lines[0].size() == 40 ? " outside the Z85 alphabet" : "")) +
        "; " + kKeygenHint);
  }
  return lines[0];
}

std::vector<std::string> write_curve_keys(const std::string& directory, const std::vector<std::string>& names) {
  std::vector<std::string> all = {"coupler"};
  std::set<std::string> seen = {"coupler"};
  for (const auto& name : names) {
    require(protocol::is_valid_name(name), "invalid participant name '" + name + "': names are 1 to " +
                                               std::to_string(protocol::kMaxNameLength) +
                                               " characters from [A-Za-z0-9_.-]");
    require(seen.insert(name).second, "participant name '" + name +
                                          "' is given twice (the coupler's keys are always "
                                          "written, as coupler.public / coupler.secret)");
    all.push_back(name);
  }
  namespace fs = std::filesystem;
  std::error_code error;
  if (!fs::exists(directory)) {
    fs::create_directories(directory, error);
    require(!error, "cannot create " + directory + ": " + error.message());
    fs::permissions(directory, fs::perms::owner_all, error);
  }
  require(fs::is_directory(directory), directory + " is not a directory");
  for (const auto& name : all) {
    for (const char* suffix : {".public", ".secret"}) {
      const std::string file = (fs::path(directory) / (name + suffix)).string();
      require(!fs::exists(file), file +
                                     " exists already: keygen never overwrites keys (remove the old ones first, "
                                     "and give the new public keys to every host that needs them)");
    }
  }
  std::vector<std::string> written;
  for (const auto& name : all) {
    const transport::CurveKeyPair pair = transport::generate_curve_key_pair();
    const std::string secret = (fs::path(directory) / (name + ".secret")).string();
    const std::string public_file = (fs::path(directory) / (name + ".public")).string();
    write_new_file(secret, key_file_text(name, CurveKeyKind::secret, pair.secret_key), 0600);
    write_new_file(public_file, key_file_text(name, CurveKeyKind::public_key, pair.public_key), 0644);
    written.push_back(public_file);
    written.push_back(secret);
  }
  return written;
}

}  // namespace cosim
