#pragma once
// The one style of enum names (issue 13 §3): each enum has one table of {value, name} pairs in
// its .cpp, and its toString / parse functions are the two look-ups below over that table. The
// first entry of a value is its name; later entries of the same value are aliases that parse
// (e.g. a tracker's "OUT_OF_VOLUME" for OutOfView) but are never written. A table lists every
// enumerator: the .cpp static_asserts its length against the enum's last value.
#include <cstddef>
#include <iterator>
#include <string_view>

namespace tofgate {

template <class E>
struct EnumName {
  E value;
  const char* name;
};

/// The name of v in table (its first entry), or `unknown` for a value the table lacks.
template <class E, std::size_t N>
constexpr const char* enumName(const EnumName<E> (&table)[N], E v, const char* unknown = "?") {
  for (const EnumName<E>& e : table)
    if (e.value == v) return e.name;
  return unknown;
}

/// The value named s (a name or an alias, exact match); false, *out untouched, if none.
template <class E, std::size_t N>
bool parseEnumName(const EnumName<E> (&table)[N], std::string_view s, E* out) {
  for (const EnumName<E>& e : table)
    if (s == e.name) {
      *out = e.value;
      return true;
    }
  return false;
}

}  // namespace tofgate
