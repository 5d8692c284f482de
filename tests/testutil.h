// tests/testutil.h - helpers shared by the tests: temp dirs, running the CLI.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace testutil {

namespace fs = std::filesystem;

/// A fresh directory under the system temp dir, removed when the object goes.
struct TempDir {
    fs::path path;
    explicit TempDir(const std::string& tag) {
        static int counter = 0;
        path = fs::temp_directory_path() /
               ("cloudmorph-test-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
        fs::remove_all(path);
        fs::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
    std::string operator/(const std::string& name) const { return (path / name).string(); }
};

struct RunResult {
    int exitCode = -1;
    std::string out, err;
};

inline std::string slurp(const std::string& path) {
    std::ifstream is(path);
    std::stringstream ss;
    ss << is.rdbuf();
    return ss.str();
}

inline void writeText(const std::string& path, const std::string& text) {
    std::ofstream os(path);
    os << text;
}

/// Run the cloudmorph CLI with `args` (a shell-quoted string).
inline RunResult runCli(const std::string& args) {
    static int counter = 0;
    const std::string base =
        (fs::temp_directory_path() / ("cloudmorph-cli-" + std::to_string(::getpid()) + "-" + std::to_string(counter++)))
            .string();
    const std::string cmd = std::string("'") + CLOUD_CLI + "' " + args + " >'" + base + ".out' 2>'" + base + ".err'";
    const int status = std::system(cmd.c_str());
    RunResult r;
    r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(base + ".out");
    r.err = slurp(base + ".err");
    std::error_code ec;
    fs::remove(base + ".out", ec);
    fs::remove(base + ".err", ec);
    return r;
}

}  // namespace testutil
