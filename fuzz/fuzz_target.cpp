// libFuzzer entry point; FUZZ_TARGET selects the front end (scene, obj, ply, stl, vdb).
#include <cstring>

#include "fuzz/fuzz_inputs.h"

#ifndef FUZZ_TARGET
#error "define FUZZ_TARGET"
#endif
#define CLOUD_STR2(x) #x
#define CLOUD_STR(x) CLOUD_STR2(x)

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const char* t = CLOUD_STR(FUZZ_TARGET);
    if (!std::strcmp(t, "scene"))
        cloudfuzz::scene(data, size);
    else if (!std::strcmp(t, "vdb"))
        cloudfuzz::vdb(data, size);
    else if (!std::strcmp(t, "obj"))
        cloudfuzz::mesh(data, size, ".obj");
    else if (!std::strcmp(t, "ply"))
        cloudfuzz::mesh(data, size, ".ply");
    else
        cloudfuzz::mesh(data, size, ".stl");
    return 0;  // a cloud::Error is a clean rejection; anything else aborts the fuzzer
}
