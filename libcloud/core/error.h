// libcloud/core/error.h - typed exceptions. The library throws; only the CLI prints and exits.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace cloud {

/// Base of every error the library reports.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// A value (parameter, scene key, mesh content) is outside what is accepted.
class ValueError : public Error {
public:
    using Error::Error;
};

/// A file could not be read, parsed or written.
class IoError : public Error {
public:
    using Error::Error;
};

/// A request would need more memory than the configured limit.
class ResourceError : public Error {
public:
    using Error::Error;
};

/// A CUDA runtime call failed, or CUDA was asked for where there is none.
class CudaError : public Error {
public:
    using Error::Error;
};

}  // namespace cloud

/// Throw `Type` with a message built by streaming, e.g.
/// CLOUD_THROW(ValueError, "h=" << h << " must be > 0").
#define CLOUD_THROW(Type, msg)                \
    do {                                      \
        std::ostringstream cloud_os_;         \
        cloud_os_ << msg;                     \
        throw ::cloud::Type(cloud_os_.str()); \
    } while (0)
