// bench/bench_main.h - what the benchmarks' mains share: `--help` prints the usage; a bad
// argument or a run that throws is one line on stderr, the usage, and exit status 2.
#pragma once

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <stdexcept>
#include <string>

namespace cloud::bench {

/// A command-line argument that is not what the benchmark takes.
struct BadArgument : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// argv's `text` as a whole number in [lo, hi]; `what` names it in the error.
inline int parseInt(const char* what, const char* text, long lo, long hi) {
    char* end = nullptr;
    errno = 0;
    const long v = std::strtol(text, &end, 10);
    if (!*text || *end || errno || v < lo || v > hi)
        throw BadArgument(std::string(what) + " '" + text + "': expected a whole number in [" + std::to_string(lo) +
                          ", " + std::to_string(hi) + "]");
    return int(v);
}

/// An option that takes a value: argv[i + 1], or a BadArgument when it is missing.
inline const char* valueOf(int argc, char** argv, int& i) {
    if (i + 1 >= argc) throw BadArgument(std::string(argv[i]) + ": expected a value after it");
    return argv[++i];
}

/// Runs `body` (returning the exit status) unless argv asks for the usage.
template <class Body>
int benchMain(const char* name, const char* usage, int argc, char** argv, Body body) {
    for (int i = 1; i < argc; ++i)
        if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
            std::printf("usage: %s %s", name, usage);
            return 0;
        }
    try {
        return body();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: %s\nusage: %s %s", name, e.what(), name, usage);
        return 2;
    }
}

}  // namespace cloud::bench
