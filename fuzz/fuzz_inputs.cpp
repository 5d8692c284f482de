#include "fuzz/fuzz_inputs.h"

#include <cstdio>
#include <fstream>
#include <unistd.h>

#include "libcloud/core/error.h"
#include "libcloud/geometry/mesh.h"
#include "libcloud/scene/scene.h"
#include "vdb/dense_field.h"

namespace cloudfuzz {

namespace {
std::string tempFile(const uint8_t* data, std::size_t size, const char* ext) {
    static int counter = 0;
    std::string p = "/tmp/cloudfuzz-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ext;
    std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(data), std::streamsize(size));
    return p;
}

template <typename F>
int guarded(const F& f, std::string* why) {
    try {
        f();
        return 0;
    } catch (const cloud::Error& e) {
        if (why) *why = e.what();
        return 1;
    }
}
}  // namespace

int scene(const uint8_t* data, std::size_t size, std::string* why) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    return guarded([&] { cloud::parseScene(text, "fuzz.json"); }, why);
}

int mesh(const uint8_t* data, std::size_t size, const char* ext, std::string* why) {
    const std::string p = tempFile(data, size, ext);
    const int r = guarded([&] { cloud::loadMesh(p); }, why);
    std::remove(p.c_str());
    return r;
}

int vdb(const uint8_t* data, std::size_t size, std::string* why) {
    const std::string p = tempFile(data, size, ".vdb");
    const int r = guarded([&] { cloud::loadSdfField(p, 256.0 * (1 << 20)); }, why);
    std::remove(p.c_str());
    return r;
}

}  // namespace cloudfuzz
