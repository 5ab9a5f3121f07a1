#pragma once
// Strict reading of TOML configuration files (toml++), for parsing once into immutable structs.
//
// `ConfigTable` wraps one TOML table and remembers which keys were read. Every accessor validates type and
// physical range; `finish()` reports any key that was never read (a typo must not be silently ignored).
// Every error is a cosim::ConfigError whose message names the file, the line, the key (dotted path), the
// value and what was expected, e.g.
//   configs/lamb.toml:12:1: key 'material.poisson_ratio' = 0.5: expected a number in (-1, 0.5)

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "cosim/common/error.hpp"


namespace cosim {

class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& message) : Error(message) {}
};

/// An open interval, closed interval or half-line for numeric validation, with its own description.
struct Range {
  double low = -std::numeric_limits<double>::infinity();
  double high = std::numeric_limits<double>::infinity();
  bool low_inclusive = true;
  bool high_inclusive = true;

  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), false, true}; }
  static Range non_negative() { return {0.0, std::numeric_limits<double>::infinity(), true, true}; }
  static Range any() { return {}; }
  static Range closed(double low, double high) { return {low, high, true, true}; }
  static Range open(double low, double high) { return {low, high, false, false}; }
  [[nodiscard]] bool contains(double value) const;
  [[nodiscard]] std::string describe() const;
};

class ConfigDocument;

class ConfigTable {
 public:
  ConfigTable(std::shared_ptr<const ConfigDocument> document, const toml::table* table, std::string path);
  ConfigTable(const ConfigTable&) = delete;
  ConfigTable& operator=(const ConfigTable&) = delete;
  ConfigTable(ConfigTable&&) noexcept = default;
  ConfigTable& operator=(ConfigTable&&) noexcept = default;
  ~ConfigTable() = default;

  [[nodiscard]] bool has(const std::string& key) const;
  /// The keys of this table, in file order (for tables whose keys are names chosen by the user).
  [[nodiscard]] std::vector<std::string> keys() const;

  /// A required number (integers are accepted) inside `range`; `unit` is only used in messages.
  double number(const std::string& key, const Range& range, const std::string& unit = "");
  double number_or(const std::string& key, double fallback, const Range& range, const std::string& unit = "");
  std::int64_t integer(const std::string& key, std::int64_t low, std::int64_t high);
  std::int64_t integer_or(const std::string& key, std::int64_t fallback, std::int64_t low, std::int64_t high);
  std::string string(const std::string& key);
  std::string string_or(const std::string& key, const std::string& fallback);
  /// A string that must be one of `choices`.
  std::string choice(const std::string& key, const std::vector<std::string>& choices);
  std::string choice_or(const std::string& key, const std::string& fallback, const std::vector<std::string>& choices);
  bool boolean_or(const std::string& key, bool fallback);
  /// Either the string "auto" (returns nullopt) or a number inside `range`.
  std::optional<double> number_or_auto(const std::string& key, const Range& range, const std::string& unit = "");
  std::vector<double> number_array(const std::string& key, std::size_t expected_size, const Range& range);
  /// An array of integers, each in [low, high] (any length, possibly empty); `fallback` when absent.
  std::vector<std::int64_t> integer_array_or(const std::string& key, const std::vector<std::int64_t>& fallback,
                                             std::int64_t low, std::int64_t high);
  /// An array of `n_rows` arrays of `n_columns` numbers each (a matrix, row by row: [[a, b], [c, d]]),
  /// every entry inside `range`; returned row-major.
  std::vector<double> number_matrix(const std::string& key, std::size_t n_rows, std::size_t n_columns,
                                    const Range& range);
  std::vector<std::string> string_array_or(const std::string& key, const std::vector<std::string>& fallback,
                                           const std::vector<std::string>& choices);
  /// An array of non-empty strings, each free (names chosen by the user, e.g. Gmsh physical groups).
  std::vector<std::string> string_array_or(const std::string& key, const std::vector<std::string>& fallback);

  ConfigTable table(const std::string& key);
  std::optional<ConfigTable> optional_table(const std::string& key);
  /// An array of tables ([[key]] in TOML); empty when absent and `required` is false.
  std::vector<ConfigTable> table_array(const std::string& key, bool required);

  /// Throws a ConfigError for every key of this table that no accessor has read.
  void finish() const;

  /// Builds an error for `key` (or for the table itself when `key` is empty) with file:line:column.
  [[nodiscard]] ConfigError error(const std::string& key, const std::string& what) const;
  /// "file:line:column" of `key` (or of the table itself when `key` is empty or absent), for messages issued
  /// after parsing that point at a value read earlier (a source found outside the mesh, two sections that
  /// must agree).
  [[nodiscard]] std::string location_of(const std::string& key = "") const;

  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& file() const;

 private:
  const toml::node* node(const std::string& key);
  [[nodiscard]] std::string key_path(const std::string& key) const;

  std::shared_ptr<const ConfigDocument> document_;
  const toml::table* table_;
  std::string path_;
  std::set<std::string> read_keys_;
};

/// A parsed TOML file. `root()` gives the top-level table.
class ConfigDocument : public std::enable_shared_from_this<ConfigDocument> {
 public:
  /// Parses `file`; throws ConfigError for an unreadable file or a TOML syntax error (with line and column).
  static std::shared_ptr<ConfigDocument> parse_file(const std::string& file);
  /// Parses TOML text; `source_name` stands in for the file name in messages.
  static std::shared_ptr<ConfigDocument> parse_string(const std::string& text, const std::string& source_name);

  ConfigTable root() const;
  [[nodiscard]] const std::string& file() const { return file_; }
  /// The file's text exactly as read (stored with results for provenance).
  [[nodiscard]] const std::string& text() const { return text_; }
  [[nodiscard]] const toml::table& table() const { return *table_; }

  ConfigDocument(std::string file, std::string text, std::unique_ptr<toml::table> table);
  ~ConfigDocument();
  ConfigDocument(const ConfigDocument&) = delete;
  ConfigDocument& operator=(const ConfigDocument&) = delete;

 private:
  std::string file_;
  std::string text_;
  std::unique_ptr<toml::table> table_;
};

/// Formats a double so that it reads back identically (17 significant digits, shortest form).
std::string format_number(double value);

}  // namespace cosim
