// fuzz/fuzz_inputs.h - the input front ends under fuzzing: scene text, mesh files, VDB files.
// Each takes raw bytes and must either succeed or throw a cloud::Error; anything else (a
// crash, a sanitizer report, another exception type) is a finding. Shared by the libFuzzer
// targets (scripts/fuzz.sh) and the corpus regression test that CI runs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace cloudfuzz {

/// 0 = accepted, 1 = rejected with a cloud::Error (message in `why` if given).
int scene(const uint8_t* data, std::size_t size, std::string* why = nullptr);
/// The bytes as a mesh file; `ext` picks the assimp reader (".obj", ".ply", ".stl", ...).
int mesh(const uint8_t* data, std::size_t size, const char* ext, std::string* why = nullptr);
/// The bytes as a VDB file read as a target level set.
int vdb(const uint8_t* data, std::size_t size, std::string* why = nullptr);

}  // namespace cloudfuzz
