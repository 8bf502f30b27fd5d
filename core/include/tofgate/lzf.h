#pragma once
// LZF (the compression used by PCD binary_compressed). Format-compatible with liblzf.
#include <cstddef>
#include <cstdint>
#include <string>

namespace tofgate::lzf {

/// Compresses in; returns the compressed bytes (may be longer than in for incompressible data).
std::string compress(const std::uint8_t* in, size_t n);

/// Decompresses exactly out_size bytes; returns false on any malformed or short input.
bool decompress(const std::uint8_t* in, size_t n, std::uint8_t* out, size_t out_size);

}  // namespace tofgate::lzf
