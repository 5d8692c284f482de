// libcloud/core/fileutil.h - atomic output: write to a temporary name beside the target, then
// rename. A failure leaves no partial file behind.
#pragma once

#include <functional>
#include <string>

namespace cloud {

/// Call `write(tmpPath)` and rename tmpPath to `path` when it returns. If it throws, the
/// temporary file is removed and the exception propagates; `path` is never half-written.
void writeAtomically(const std::string& path, const std::function<void(const std::string&)>& write);

/// Quote a path for messages.
inline std::string qpath(const std::string& s) { return "'" + s + "'"; }

}  // namespace cloud
