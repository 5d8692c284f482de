// libcloud/core/hash.h - FNV-1a, the hash of the density checksums and of a checkpoint's scene.
#pragma once

#include <cstdint>
#include <string>

namespace cloud {

/// 64-bit FNV-1a over the bytes fed to it, in order: fixed and portable (std::hash is
/// implementation-defined), so a checksum or a scene's identity is the same on every build.
/// A word goes in as its four bytes, least significant first.
struct Fnv1a {
    uint64_t value = 1469598103934665603ull;  ///< the offset basis, then the hash so far

    void byte(unsigned char c) { value = (value ^ c) * 1099511628211ull; }
    void word(uint32_t w) {
        for (int b = 0; b < 4; ++b) byte(static_cast<unsigned char>(w >> (8 * b)));
    }
    void bytes(const std::string& s) {
        for (unsigned char c : s) byte(c);
    }
};

}  // namespace cloud
