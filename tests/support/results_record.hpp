#pragma once
// Test support: record a verification number (a misfit, a drift, an energy balance, a reflection coefficient...)
// for the generated results table, docs/RESULTS.md (scripts/make_results.py reads the records and writes it).
//
//   cosim::testing::record_result("lamb_coupled.small.x1000.vs_mono.uz", m.vs_mono_uz, at_most(0.02),
//                                 Unit::fraction, "x1000 uz against the monolithic SEM");
//   CHECK(m.vs_mono_uz <= 0.02);  // the assertion stays as it was: recording asserts nothing
//
// Each record is one JSON line in RESULTS_DIR/<test case file name>.jsonl: the key (stable, dotted; its first
// part names the table's section), the value, the target the test asserts and whether the value meets it, the
// unit, a description and the test case's name (from which the table gives the command that reproduces it:
// `ctest --test-dir build -R '^<name>$'`). RESULTS_DIR is $COSIM_RESULTS_DIR if set, else BINARY_DIR/results.
// One file per test case: CTest runs each test case in a process of its own, so concurrent test processes never
// write the same file. The file is emptied when its test case starts (the listener in tests/catch_main.cpp) and,
// without the listener, at the test case's first record in the process: a test that stops recording leaves no
// stale rows behind. Test cases tagged [slow] (not run by CTest) write into RESULTS_DIR/reference/ instead, which
// the CI-sized table does not read.

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

namespace cosim::testing {

/// What a test asserts about a recorded value.
struct Target {
  enum class Relation { below, at_most, above, at_least, equal_to, within_margin };
  Relation relation = Relation::at_most;
  double limit = 0.0;
  double margin = 0.0;  ///< within_margin only: |value − limit| ≤ margin

  [[nodiscard]] bool met_by(double value) const {
    switch (relation) {
      case Relation::below: return value < limit;
      case Relation::at_most: return value <= limit;
      case Relation::above: return value > limit;
      case Relation::at_least: return value >= limit;
      case Relation::equal_to: return value == limit;
      case Relation::within_margin: return std::abs(value - limit) <= margin;
    }
    return false;
  }
};

inline Target below(double limit) { return {Target::Relation::below, limit, 0.0}; }
inline Target at_most(double limit) { return {Target::Relation::at_most, limit, 0.0}; }
inline Target above(double limit) { return {Target::Relation::above, limit, 0.0}; }
inline Target at_least(double limit) { return {Target::Relation::at_least, limit, 0.0}; }
inline Target equal_to(double limit) { return {Target::Relation::equal_to, limit, 0.0}; }
inline Target within(double centre, double margin) { return {Target::Relation::within_margin, centre, margin}; }

/// How the table shows a value. fraction: a dimensionless ratio shown in per cent (misfits, reflected energy);
/// ratio: a dimensionless number shown as it is; the others are physical units.
enum class Unit { fraction, ratio, metre, metre_per_second, joule_per_metre, degree, count };

/// Whether the table shows the value. round_off: a quantity at round-off (an interface drift, a residual), whose
/// digits change with the CPU's vector unit and the compiler's contractions; wall_time: a time measured on the
/// clock, which varies with the machine and its load. For both the table shows only that it meets its target.
enum class Shown { value, round_off, wall_time };

namespace detail {

inline const char* unit_name(Unit unit) {
  switch (unit) {
    case Unit::fraction: return "fraction";
    case Unit::ratio: return "ratio";
    case Unit::metre: return "m";
    case Unit::metre_per_second: return "m/s";
    case Unit::joule_per_metre: return "J/m";
    case Unit::degree: return "deg";
    case Unit::count: return "count";
  }
  return "";
}

inline const char* relation_name(Target::Relation relation) {
  switch (relation) {
    case Target::Relation::below: return "<";
    case Target::Relation::at_most: return "<=";
    case Target::Relation::above: return ">";
    case Target::Relation::at_least: return ">=";
    case Target::Relation::equal_to: return "==";
    case Target::Relation::within_margin: return "+-";
  }
  return "";
}

inline std::string json_string(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += escaped;
    } else {
      out += c;  // UTF-8 passes through
    }
  }
  return out + "\"";
}

inline std::string json_number(double value) {
  if (std::isnan(value)) return "NaN";  // what Python's json module reads
  if (std::isinf(value)) return value > 0 ? "Infinity" : "-Infinity";
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

/// The test case's records file name: its name with every character but [A-Za-z0-9_-] replaced by '_', cut to
/// 100 characters, and the FNV-1a hash of the whole name (distinct names give distinct files).
inline std::string records_file_name(const std::string& test_name) {
  std::string stem;
  for (const char c : test_name.substr(0, 100)) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    stem += plain ? c : '_';
  }
  std::uint64_t hash = 14695981039346656037ull;
  for (const char c : test_name) {
    hash ^= static_cast<unsigned char>(c);
    hash *= 1099511628211ull;
  }
  char suffix[24];
  std::snprintf(suffix, sizeof suffix, "-%016llx.jsonl", static_cast<unsigned long long>(hash));
  return stem + suffix;
}

inline std::filesystem::path results_directory(bool slow) {
  const char* from_environment = std::getenv("COSIM_RESULTS_DIR");
  std::filesystem::path directory =
      from_environment && *from_environment ? std::filesystem::path(from_environment)
                                            : std::filesystem::path(COSIM_BINARY_DIR) / "results";
  if (slow) directory /= "reference";
  return directory;
}

/// The test case running now, as the listener of tests/catch_main.cpp saw it start.
struct CurrentTestCase {
  std::string name;
  bool slow = false;
  bool known = false;  ///< false without the listener: the name is then Catch's, the tags unknown
};

inline CurrentTestCase& current_test_case() {
  static CurrentTestCase current;
  return current;
}

inline std::filesystem::path records_path(const std::string& test_name, bool slow) {
  return results_directory(slow) / records_file_name(test_name);
}

}  // namespace detail

/// Called when a test case starts (tests/catch_main.cpp): empties its records file.
inline void start_recording(const std::string& test_name, bool slow) {
  detail::CurrentTestCase& current = detail::current_test_case();
  current.name = test_name;
  current.slow = slow;
  current.known = true;
  std::error_code ignored;
  std::filesystem::remove(detail::records_path(test_name, slow), ignored);
}

/// Appends one record for the running test case. Asserts nothing: the test's own CHECK stays the assertion.
inline void record_result(const std::string& key, double value, const Target& target, Unit unit,
                          const std::string& description, Shown shown = Shown::value) {
  const detail::CurrentTestCase& current = detail::current_test_case();
  const std::string test_name = current.known ? current.name : Catch::getResultCapture().getCurrentTestName();
  const std::filesystem::path path = detail::records_path(test_name, current.slow);
  // Without the listener, the first record of a test case in this process starts its file afresh.
  static std::set<std::string> started;
  const bool first = started.insert(test_name).second;
  std::error_code error;
  std::filesystem::create_directories(path.parent_path(), error);
  std::ofstream out(path, (first && !current.known) ? std::ios::trunc : std::ios::app);
  if (!out) {
    std::fprintf(stderr, "record_result: cannot write %s (the results table will miss '%s')\n", path.c_str(),
                 key.c_str());
    return;
  }
  out << "{\"key\": " << detail::json_string(key) << ", \"value\": " << detail::json_number(value)
      << ", \"relation\": " << detail::json_string(detail::relation_name(target.relation))
      << ", \"target\": " << detail::json_number(target.limit);
  if (target.relation == Target::Relation::within_margin) out << ", \"margin\": " << detail::json_number(target.margin);
  out << ", \"met\": " << (target.met_by(value) ? "true" : "false") << ", \"unit\": "
      << detail::json_string(detail::unit_name(unit)) << ", \"shown\": "
      << detail::json_string(shown == Shown::round_off ? "round_off" : shown == Shown::wall_time ? "wall_time" : "value")
      << ", \"description\": " << detail::json_string(description) << ", \"test\": " << detail::json_string(test_name)
      << "}\n";
}

}  // namespace cosim::testing
