#include "cosim/common/config.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace cosim {

namespace {

std::string location(const std::string& file, const toml::source_region& region) {
  std::ostringstream out;
  out << file;
  if (region.begin.line > 0) out << ':' << region.begin.line << ':' << region.begin.column;
  return out.str();
}

std::string describe_node(const toml::node& node) {
  std::ostringstream out;
  if (node.is_string()) {
    out << '"' << *node.value<std::string>() << '"';
  } else if (node.is_integer()) {
    out << *node.value<std::int64_t>();
  } else if (node.is_floating_point()) {
    out << format_number(*node.value<double>());
  } else if (node.is_boolean()) {
    out << (*node.value<bool>() ? "true" : "false");
  } else if (node.is_table()) {
    out << "(a table)";
  } else if (node.is_array()) {
    out << "(an array)";
  } else {
    out << "(a date/time)";
  }
  return out.str();
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += ", ";
    out += '"' + items[i] + '"';
  }
  return out;
}

}  // namespace

std::string format_number(double value) {
  std::ostringstream out;
  out << std::setprecision(17) << value;
  // Prefer the shortest representation that reads back identically.
  for (int digits = 6; digits < 17; ++digits) {
    std::ostringstream trial;
    trial << std::setprecision(digits) << value;
    if (std::stod(trial.str()) == value) return trial.str();
  }
  return out.str();
}

bool Range::contains(double value) const {
  if (!std::isfinite(value)) return false;
  const bool above = low_inclusive ? value >= low : value > low;
  const bool below = high_inclusive ? value <= high : value < high;
  return above && below;
}

std::string Range::describe() const {
  const bool low_finite = std::isfinite(low);
  const bool high_finite = std::isfinite(high);
  if (!low_finite && !high_finite) return "a finite number";
  if (!high_finite) return std::string("a number ") + (low_inclusive ? ">= " : "> ") + format_number(low);
  if (!low_finite) return std::string("a number ") + (high_inclusive ? "<= " : "< ") + format_number(high);
  return std::string("a number in ") + (low_inclusive ? "[" : "(") + format_number(low) + ", " +
         format_number(high) + (high_inclusive ? "]" : ")");
}

// ---------------------------------------------------------------------------------------------------------
ConfigDocument::ConfigDocument(std::string file, std::string text, std::unique_ptr<toml::table> table)
    : file_(std::move(file)), text_(std::move(text)), table_(std::move(table)) {}

ConfigDocument::~ConfigDocument() = default;

std::shared_ptr<ConfigDocument> ConfigDocument::parse_string(const std::string& text,
                                                             const std::string& source_name) {
  try {
    auto parsed = std::make_unique<toml::table>(toml::parse(text, source_name));
    return std::make_shared<ConfigDocument>(source_name, text, std::move(parsed));
  } catch (const toml::parse_error& error) {
    std::ostringstream message;
    message << location(source_name, error.source()) << ": TOML syntax error: " << error.description();
    throw ConfigError(message.str());
  }
}

std::shared_ptr<ConfigDocument> ConfigDocument::parse_file(const std::string& file) {
  std::ifstream input(file, std::ios::binary);
  if (!input) {
    throw ConfigError(file + ": cannot open the configuration file (does it exist and is it readable?)");
  }
  std::ostringstream buffer;
  buffer << input.rdbuf();
  if (input.bad()) throw ConfigError(file + ": error while reading the configuration file");
  return parse_string(buffer.str(), file);
}

ConfigTable ConfigDocument::root() const { return ConfigTable(shared_from_this(), table_.get(), ""); }

// ---------------------------------------------------------------------------------------------------------
ConfigTable::ConfigTable(std::shared_ptr<const ConfigDocument> document, const toml::table* table,
                         std::string path)
    : document_(std::move(document)), table_(table), path_(std::move(path)) {}

const std::string& ConfigTable::file() const { return document_->file(); }

std::string ConfigTable::key_path(const std::string& key) const {
  if (path_.empty()) return key;
  if (key.empty()) return path_;
  return path_ + "." + key;
}

ConfigError ConfigTable::error(const std::string& key, const std::string& what) const {
  const toml::node* found = key.empty() ? nullptr : table_->get(key);
  const toml::source_region region = found != nullptr ? found->source() : table_->source();
  std::ostringstream message;
  message << location(file(), region) << ": ";
  if (key.empty()) {
    message << (path_.empty() ? std::string("top level") : "table [" + path_ + "]");
  } else {
    message << "key '" << key_path(key) << "'";
    if (found != nullptr) message << " = " << describe_node(*found);
  }
  message << ": " << what;
  return ConfigError(message.str());
}

std::string ConfigTable::location_of(const std::string& key) const {
  const toml::node* found = key.empty() ? nullptr : table_->get(key);
  return location(file(), found != nullptr ? found->source() : table_->source());
}

bool ConfigTable::has(const std::string& key) const { return table_->contains(key); }

std::vector<std::string> ConfigTable::keys() const {
  std::vector<std::pair<std::size_t, std::string>> ordered;  // toml++ tables are maps: restore file order
  for (const auto& [key, value] : *table_) {
    const auto& begin = key.source().begin;
    ordered.emplace_back(static_cast<std::size_t>(begin.line) * 100000 + begin.column, std::string(key.str()));
  }
  std::sort(ordered.begin(), ordered.end());
  std::vector<std::string> names;
  for (auto& entry : ordered) names.push_back(std::move(entry.second));
  return names;
}

const toml::node* ConfigTable::node(const std::string& key) {
  read_keys_.insert(key);
  return table_->get(key);
}

double ConfigTable::number(const std::string& key, const Range& range, const std::string& unit) {
  const toml::node* found = node(key);
  const std::string with_unit = range.describe() + (unit.empty() ? "" : " (" + unit + ")");
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + with_unit);
  if (!found->is_number()) throw error(key, "wrong type: expected " + with_unit);
  const double value = *found->value<double>();
  if (!range.contains(value)) throw error(key, "out of range: expected " + with_unit);
  return value;
}

double ConfigTable::number_or(const std::string& key, double fallback, const Range& range,
                              const std::string& unit) {
  if (!has(key)) {
    read_keys_.insert(key);
    return fallback;
  }
  return number(key, range, unit);
}

std::int64_t ConfigTable::integer(const std::string& key, std::int64_t low, std::int64_t high) {
  const toml::node* found = node(key);
  const std::string expected =
      "an integer in [" + std::to_string(low) + ", " + std::to_string(high) + "]";
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + expected);
  if (!found->is_integer()) throw error(key, "wrong type: expected " + expected);
  const std::int64_t value = *found->value<std::int64_t>();
  if (value < low || value > high) throw error(key, "out of range: expected " + expected);
  return value;
}

std::int64_t ConfigTable::integer_or(const std::string& key, std::int64_t fallback, std::int64_t low,
                                     std::int64_t high) {
  if (!has(key)) {
    read_keys_.insert(key);
    return fallback;
  }
  return integer(key, low, high);
}

std::string ConfigTable::string(const std::string& key) {
  const toml::node* found = node(key);
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected a string");
  if (!found->is_string()) throw error(key, "wrong type: expected a string");
  return *found->value<std::string>();
}

std::string ConfigTable::string_or(const std::string& key, const std::string& fallback) {
  if (!has(key)) {
    read_keys_.insert(key);
    return fallback;
  }
  return string(key);
}

std::string ConfigTable::choice(const std::string& key, const std::vector<std::string>& choices) {
  const toml::node* found = node(key);
  const std::string expected = "one of " + join(choices);
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + expected);
  if (!found->is_string()) throw error(key, "wrong type: expected " + expected);
  std::string value = *found->value<std::string>();
  for (const auto& allowed : choices) {
    if (value == allowed) return value;
  }
  throw error(key, "unknown value: expected " + expected);
}

std::string ConfigTable::choice_or(const std::string& key, const std::string& fallback,
                                   const std::vector<std::string>& choices) {
  if (!has(key)) {
    read_keys_.insert(key);
    return fallback;
  }
  return choice(key, choices);
}

bool ConfigTable::boolean_or(const std::string& key, bool fallback) {
  const toml::node* found = node(key);
  if (found == nullptr) return fallback;
  if (!found->is_boolean()) throw error(key, "wrong type: expected true or false");
  return *found->value<bool>();
}

std::optional<double> ConfigTable::number_or_auto(const std::string& key, const Range& range,
                                                  const std::string& unit) {
  const toml::node* found = node(key);
  const std::string expected =
      "\"auto\" or " + range.describe() + (unit.empty() ? "" : " (" + unit + ")");
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + expected);
  if (found->is_string()) {
    if (*found->value<std::string>() == "auto") return std::nullopt;
    throw error(key, "unknown value: expected " + expected);
  }
  if (!found->is_number()) throw error(key, "wrong type: expected " + expected);
  const double value = *found->value<double>();
  if (!range.contains(value)) throw error(key, "out of range: expected " + expected);
  return value;
}

std::vector<double> ConfigTable::number_array(const std::string& key, std::size_t expected_size,
                                              const Range& range) {
  const toml::node* found = node(key);
  const std::string expected =
      "an array of " + std::to_string(expected_size) + " numbers, each " + range.describe();
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + expected);
  const toml::array* array = found->as_array();
  if (array == nullptr || array->size() != expected_size) throw error(key, "expected " + expected);
  std::vector<double> values;
  for (const toml::node& element : *array) {
    if (!element.is_number() || !range.contains(*element.value<double>())) {
      throw error(key, "expected " + expected);
    }
    values.push_back(*element.value<double>());
  }
  return values;
}

std::vector<std::int64_t> ConfigTable::integer_array_or(const std::string& key,
                                                        const std::vector<std::int64_t>& fallback, std::int64_t low,
                                                        std::int64_t high) {
  const toml::node* found = node(key);
  if (found == nullptr) return fallback;
  const std::string expected =
      "an array of integers, each in [" + std::to_string(low) + ", " + std::to_string(high) + "]";
  const toml::array* array = found->as_array();
  if (array == nullptr) throw error(key, "wrong type: expected " + expected);
  std::vector<std::int64_t> values;
  for (const toml::node& element : *array) {
    if (!element.is_integer()) throw error(key, "wrong type: expected " + expected);
    const std::int64_t value = *element.value<std::int64_t>();
    if (value < low || value > high) throw error(key, "value " + std::to_string(value) + ": expected " + expected);
    values.push_back(value);
  }
  return values;
}

std::vector<double> ConfigTable::number_matrix(const std::string& key, std::size_t n_rows, std::size_t n_columns,
                                               const Range& range) {
  const toml::node* found = node(key);
  const std::string expected = "an array of " + std::to_string(n_rows) + " arrays of " + std::to_string(n_columns) +
                               " numbers (row by row), each " + range.describe();
  if (found == nullptr) throw error("", "missing required key '" + key_path(key) + "': expected " + expected);
  const toml::array* rows = found->as_array();
  if (rows == nullptr || rows->size() != n_rows) throw error(key, "expected " + expected);
  std::vector<double> values;
  for (const toml::node& row_node : *rows) {
    const toml::array* row = row_node.as_array();
    if (row == nullptr || row->size() != n_columns) throw error(key, "expected " + expected);
    for (const toml::node& element : *row) {
      if (!element.is_number() || !range.contains(*element.value<double>())) {
        throw error(key, "expected " + expected);
      }
      values.push_back(*element.value<double>());
    }
  }
  return values;
}

std::vector<std::string> ConfigTable::string_array_or(const std::string& key,
                                                      const std::vector<std::string>& fallback,
                                                      const std::vector<std::string>& choices) {
  const toml::node* found = node(key);
  if (found == nullptr) return fallback;
  const std::string expected = "an array of strings, each one of " + join(choices);
  const toml::array* array = found->as_array();
  if (array == nullptr) throw error(key, "wrong type: expected " + expected);
  std::vector<std::string> values;
  for (const toml::node& element : *array) {
    if (!element.is_string()) throw error(key, "wrong type: expected " + expected);
    const std::string value = *element.value<std::string>();
    bool known = false;
    for (const auto& allowed : choices) known = known || value == allowed;
    if (!known) throw error(key, "unknown value \"" + value + "\": expected " + expected);
    values.push_back(value);
  }
  return values;
}

std::vector<std::string> ConfigTable::string_array_or(const std::string& key,
                                                      const std::vector<std::string>& fallback) {
  const toml::node* found = node(key);
  if (found == nullptr) return fallback;
  const toml::array* array = found->as_array();
  if (array == nullptr) throw error(key, "wrong type: expected an array of strings");
  std::vector<std::string> values;
  for (const toml::node& element : *array) {
    if (!element.is_string()) throw error(key, "wrong type: expected an array of strings");
    const std::string value = *element.value<std::string>();
    if (value.empty()) throw error(key, "expected non-empty strings");
    values.push_back(value);
  }
  return values;
}

ConfigTable ConfigTable::table(const std::string& key) {
  const toml::node* found = node(key);
  if (found == nullptr) throw error("", "missing required table [" + key_path(key) + "]");
  const toml::table* sub = found->as_table();
  if (sub == nullptr) throw error(key, "wrong type: expected a table [" + key_path(key) + "]");
  return ConfigTable(document_, sub, key_path(key));
}

std::optional<ConfigTable> ConfigTable::optional_table(const std::string& key) {
  if (!has(key)) {
    read_keys_.insert(key);
    return std::nullopt;
  }
  return table(key);
}

std::vector<ConfigTable> ConfigTable::table_array(const std::string& key, bool required) {
  const toml::node* found = node(key);
  std::vector<ConfigTable> tables;
  if (found == nullptr) {
    if (required) throw error("", "missing required array of tables [[" + key_path(key) + "]]");
    return tables;
  }
  const toml::array* array = found->as_array();
  if (array == nullptr || !array->is_array_of_tables()) {
    throw error(key, "wrong type: expected an array of tables [[" + key_path(key) + "]]");
  }
  std::size_t index = 0;
  for (const toml::node& element : *array) {
    tables.emplace_back(document_, element.as_table(), key_path(key) + "[" + std::to_string(index++) + "]");
  }
  return tables;
}

void ConfigTable::finish() const {
  for (const auto& [key, value] : *table_) {
    const std::string name(key.str());
    if (read_keys_.count(name) == 0) {
      std::ostringstream message;
      message << location(file(), key.source()) << ": unknown key '" << key_path(name)
              << "' (a typo? it is not used by this program; remove it or check the spelling)";
      throw ConfigError(message.str());
    }
  }
}

}  // namespace cosim
