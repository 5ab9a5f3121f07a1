#pragma once
// Test support: run one of the project's executables on a configuration, as a user would, and capture what it
// says. Shared by the bad-input tests of every solver.

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace cosim::testing {

struct ExecResult {
  int exit_code = 0;
  std::string output;  ///< what the program wrote on stderr
};

/// Writes `text` to BINARY_DIR/<folder>/<name>.toml and runs `BINARY_DIR/bin/<program> FILE --output ...
/// --quiet`, capturing stderr. Prints the exit code and the output.
inline ExecResult run_on_config(const std::string& program, const std::string& folder, const std::string& text,
                                const std::string& name) {
  const std::string binary_dir = COSIM_BINARY_DIR;
  const std::string dir = binary_dir + "/" + folder;
  std::system(("mkdir -p " + dir).c_str());
  const std::string file = dir + "/" + name + ".toml";
  std::ofstream(file) << text;
  const std::string log = dir + "/" + name + ".log";
  const std::string command =
      binary_dir + "/bin/" + program + " " + file + " --output " + dir + "/out_" + name + " --quiet 2> " + log;
  const int status = std::system(command.c_str());
  ExecResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  result.output.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  std::printf("[%s] exit %d: %s", name.c_str(), result.exit_code, result.output.c_str());
  return result;
}

inline bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// Runs tests/tools/check_xdmf.py (Debian's /usr/bin/python3, h5py) on `arguments` ("FILE.xdmf [--same-as
/// OTHER.xdmf]"): the XDMF parsed as XML, every dataset it names checked against the HDF5 file. Prints what it
/// says; returns its exit status.
inline int check_xdmf(const std::string& arguments) {
  const std::string command =
      "/usr/bin/python3 " + std::string(COSIM_SOURCE_DIR) + "/tests/tools/check_xdmf.py " + arguments + " 2>&1";
  std::fflush(nullptr);
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace cosim::testing
