// The names of hgg's enumerations, each listed once: a table of (value, name) pairs gives both
// the name of a value and the value of a name, with one error message for an unknown name.
#pragma once

#include <fmt/format.h>

#include <cstddef>
#include <stdexcept>
#include <string>

namespace hgg::detail {

template <class E>
struct NamedValue {
  E value;
  const char* name;
};

// The name of `value` in `table` ("?" for a value the table does not hold).
template <class E, std::size_t N>
const char* name_of(const NamedValue<E> (&table)[N], E value) {
  for (const auto& entry : table)
    if (entry.value == value) return entry.name;
  return "?";
}

// The value named `text`; otherwise std::invalid_argument("WHAT 'TEXT' is not one of A, B, C").
template <class E, std::size_t N>
E value_named(const NamedValue<E> (&table)[N], const std::string& text, const char* what) {
  for (const auto& entry : table)
    if (text == entry.name) return entry.value;
  std::string names;
  for (const auto& entry : table) names += (names.empty() ? "" : ", ") + std::string(entry.name);
  throw std::invalid_argument(fmt::format("{} '{}' is not one of {}", what, text, names));
}

}  // namespace hgg::detail
