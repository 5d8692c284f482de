// libcloud/core/params.h - every public knob in one table.
//
// Each parameter has a dotted name (the scene-file key path and the `--set` name), a kind,
// a unit, a default (the paper's where it gives one), an inclusive range or a list of
// choices, and one line of help. The scene parser, `--set`, `--help`, `cloudmorph params`
// and validation all read this table; nothing else declares a knob.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace cloud {

enum class ParamKind { Float, Int, Bool, Choice, String };

struct ParamInfo {
    std::string name;  ///< dotted key, e.g. "control.alpha"
    ParamKind kind;
    std::string unit;                  ///< SI unit ("m", "s", "kg/m^3", "m/s^2", "1" for none)
    std::string defaultValue;          ///< textual default, parsed like a `--set` value
    double min = 0, max = 0;           ///< inclusive range (Float, Int)
    std::vector<std::string> choices;  ///< allowed values (Choice)
    std::string help;
};

/// The table, in display order.
const std::vector<ParamInfo>& paramTable();

/// The entry of `name`, or nullptr.
const ParamInfo* findParam(const std::string& name);

/// The known name closest to `name` (Levenshtein distance), for "did you mean" messages.
std::string nearestParam(const std::string& name);

/// Edit distance between two strings.
std::size_t editDistance(const std::string& a, const std::string& b);

/// A set of parameter values, every one validated against the table. Values are kept as
/// text in canonical form and read back typed; a ParamSet starts with every default.
class ParamSet {
public:
    ParamSet();

    /// Set `name` from text (as `--set name=value` gives it).
    /// @throw ValueError naming the key, the value and what was expected.
    void set(const std::string& name, const std::string& value, const std::string& where = "");
    /// Parse and apply "name=value".
    void setAssignment(const std::string& assignment, const std::string& where = "");

    double getFloat(const std::string& name) const;
    int getInt(const std::string& name) const;
    bool getBool(const std::string& name) const;
    std::string getString(const std::string& name) const;  ///< also for Choice
    bool isDefault(const std::string& name) const;

    const std::map<std::string, std::string>& values() const { return mValues; }

private:
    const std::string& raw(const std::string& name, ParamKind kind) const;
    std::map<std::string, std::string> mValues;
};

/// How `cloudmorph params` prints the table: aligned text, a JSON array, a Markdown table.
enum class ParamFormat { Text, Json, Markdown };

/// The format named `name` ("text", "json", "markdown").
/// @throw ValueError naming --format and the accepted values.
ParamFormat parseParamFormat(const std::string& name);

/// The table (name, unit, default, range, help) for `cloudmorph params` and --help.
/// `prefix` limits the listing to names that start with it ("" for all). Text columns are as
/// wide as their longest entry plus two spaces, so no two ever touch.
std::string formatParamTable(const std::string& prefix = "", ParamFormat format = ParamFormat::Text);

}  // namespace cloud
