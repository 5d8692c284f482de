#include "libcloud/core/fileutil.h"

#include <algorithm>
#include <cstring>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <unistd.h>

#include "libcloud/core/error.h"
#include "libcloud/core/file_cursor.h"

namespace cloud {

void writeAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
    namespace fs = std::filesystem;
    static std::atomic<unsigned> counter{0};
    fs::path target(path);
    fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        CLOUD_THROW(IoError, qpath(path) << ": directory " << qpath(dir.string()) << " does not exist");
    fs::path tmp = dir / ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                          std::to_string(counter++));
    try {
        write(tmp.string());
    } catch (...) {
        fs::remove(tmp, ec);
        throw;
    }
    fs::rename(tmp, target, ec);
    if (ec) {
        std::error_code ec2;
        fs::remove(tmp, ec2);
        CLOUD_THROW(IoError, qpath(path) << ": cannot move the finished file into place: " << ec.message());
    }
}

FileCursor::FileCursor(const std::string& path, uint64_t start) : is_(path, std::ios::binary), buf_(1 << 16) {
    std::error_code ec;
    const auto n = std::filesystem::file_size(path, ec);
    if (!is_ || ec) CLOUD_THROW(IoError, qpath(path) << ": cannot open for reading");
    size_ = uint64_t(n);
    pos_ = std::min(start, size_);
    is_.seekg(std::streamoff(pos_));
}

bool FileCursor::fill() {
    is_.read(reinterpret_cast<char*>(buf_.data()), std::streamsize(buf_.size()));
    have_ = std::size_t(is_.gcount());
    at_ = 0;
    return have_ > 0;
}

bool FileCursor::read(void* out, std::size_t n) {
    if (n > remaining()) return false;
    auto* o = static_cast<unsigned char*>(out);
    for (std::size_t done = 0; done < n;) {
        if (at_ == have_ && !fill()) return false;  // the file shrank under us
        const std::size_t k = std::min(n - done, have_ - at_);
        std::memcpy(o + done, buf_.data() + at_, k);
        done += k, at_ += k;
    }
    pos_ += n;
    return true;
}

bool FileCursor::skip(uint64_t n) {
    if (n > remaining()) return false;
    const uint64_t inBuf = std::min<uint64_t>(n, have_ - at_);
    at_ += std::size_t(inBuf);
    if (n > inBuf) {
        is_.clear();
        is_.seekg(std::streamoff(pos_ + n));
        at_ = have_ = 0;
    }
    pos_ += n;
    return true;
}

}  // namespace cloud
