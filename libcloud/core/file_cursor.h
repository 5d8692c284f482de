// libcloud/core/file_cursor.h - sequential, bounds-checked reads of a binary file, for the input
// preflights (mesh_io.cpp, vdb/grid_io.cpp) that walk a file's structure before a third-party
// reader trusts the counts and sizes in it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace cloud {

class FileCursor {
public:
    /// Opens `path` at byte `start`; throws IoError if it cannot be opened.
    explicit FileCursor(const std::string& path, uint64_t start = 0);
    uint64_t size() const { return size_; }
    uint64_t pos() const { return pos_; }
    uint64_t remaining() const { return size_ - pos_; }
    /// The next `n` bytes into `out`; false (nothing consumed) if fewer than `n` remain.
    bool read(void* out, std::size_t n);
    /// Moves `n` bytes on; false (nothing consumed) if fewer than `n` remain.
    bool skip(uint64_t n);

private:
    bool fill();
    std::ifstream is_;
    std::vector<unsigned char> buf_;
    std::size_t at_ = 0, have_ = 0;
    uint64_t pos_ = 0, size_ = 0;
};

}  // namespace cloud
