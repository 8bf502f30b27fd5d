#pragma once
// Numbers in files and streams, never through the locale: std::to_chars / std::from_chars.
// (QApplication switches the process's C locale to the user's: under de_DE.UTF-8 printf writes
// "7,56" and strtod stops at the '.' of "7.56". Every file and stream tofgate writes is
// byte-identical under LC_ALL=C and LC_ALL=de_DE.UTF-8.)
#include <cstdint>
#include <string>
#include <string_view>

namespace tofgate {

/// printf("%.*f", decimals, v) of the C locale ("nan"/"inf" for non-finite values).
std::string formatFixed(double v, int decimals);
/// printf("%.*g", precision, v) of the C locale.
std::string formatGeneral(double v, int precision);
/// The whole of s (surrounding spaces and tabs allowed, a leading '+' allowed) as a number;
/// false for anything else, including out-of-range values.
bool parseNumber(std::string_view s, double* out);
bool parseNumber(std::string_view s, int* out);
/// The longest prefix of s that is a number (after leading spaces), like strtod: returns the
/// number of characters used, 0 when there is none.
size_t parseNumberPrefix(std::string_view s, double* out);

/// Seconds since 1970-01-01 UTC as ISO 8601 UTC, "2026-12-25T02:45:10Z" (the recordings' date).
std::string formatUtcIso(std::int64_t unix_s);
/// The inverse of formatUtcIso (exactly that form); false for anything else.
bool parseUtcIso(std::string_view s, std::int64_t* unix_s);

}  // namespace tofgate
