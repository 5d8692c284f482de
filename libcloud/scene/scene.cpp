#include "libcloud/scene/scene.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "libcloud/core/error.h"
#include "libcloud/core/fileutil.h"

namespace cloud {

using json = nlohmann::json;

namespace {

std::string typeName(const json& v) {
    if (v.is_number_integer()) return "an integer";
    if (v.is_number()) return "a number";
    if (v.is_boolean()) return "a boolean";
    if (v.is_string()) return "a string";
    if (v.is_array()) return "an array";
    if (v.is_object()) return "an object";
    return "null";
}

std::string nearestOf(const std::string& k, const std::vector<std::string>& keys) {
    std::string best;
    std::size_t bd = ~std::size_t(0);
    for (const auto& c : keys) {
        std::size_t d = editDistance(k, c);
        if (d < bd) bd = d, best = c;
    }
    return best;
}

Vec3f vec3(const json& v, const std::string& where) {
    if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number())
        CLOUD_THROW(ValueError, where << ": expected an array of 3 numbers, got " << v.dump());
    Vec3f r(v[0].get<float>(), v[1].get<float>(), v[2].get<float>());
    if (!isFinite(r)) CLOUD_THROW(ValueError, where << ": expected finite numbers, got " << v.dump());
    return r;
}

double number(const json& v, const std::string& where) {
    if (!v.is_number()) CLOUD_THROW(ValueError, where << ": expected a number, got " << typeName(v));
    return v.get<double>();
}

std::string resolve(const std::string& base, const std::string& p) {
    std::filesystem::path path(p);
    if (path.is_absolute() || base.empty()) return path.lexically_normal().string();
    return (std::filesystem::path(base) / path).lexically_normal().string();
}

// `${NAME}` and `${NAME:-default}` in a shape's path: the environment variable's value
// (made absolute against the current directory), else the default text (then resolved
// against the scene's directory like any path). So scenes can name the optional test
// meshes as "${CLOUD_MESH_DIR:-../shared/data/meshes}/bunny.obj".
std::string expandEnv(const std::string& p, const std::string& where) {
    std::string out;
    std::size_t i = 0;
    while (i < p.size()) {
        const std::size_t open = p.find("${", i);
        if (open == std::string::npos) break;
        const std::size_t close = p.find('}', open);
        if (close == std::string::npos) CLOUD_THROW(ValueError, where << ": '${' without '}' in " << qpath(p));
        out += p.substr(i, open - i);
        const std::string body = p.substr(open + 2, close - open - 2);
        const std::size_t dash = body.find(":-");
        const std::string name = body.substr(0, dash);
        const char* value = std::getenv(name.c_str());
        if (value && *value)
            out += std::filesystem::absolute(value).lexically_normal().string();
        else if (dash != std::string::npos)
            out += body.substr(dash + 2);
        else
            CLOUD_THROW(ValueError,
                        where << ": environment variable " << name << " is not set (in " << qpath(p) << ")");
        i = close + 1;
    }
    return out + p.substr(std::min(i, p.size()));
}

ShapeSpec parseShape(const json& o, const std::string& baseDir, const std::string& where, bool target) {
    if (!o.is_object()) CLOUD_THROW(ValueError, where << ": expected an object, got " << typeName(o));
    static const std::vector<std::string> common = {"mesh",  "vdb",       "box",     "sphere",
                                                    "scale", "translate", "up_axis", "fit"};
    std::vector<std::string> allowed = common;
    if (target) allowed.push_back("frame"), allowed.push_back("arrive");
    for (auto it = o.begin(); it != o.end(); ++it)
        if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end())
            CLOUD_THROW(ValueError, where << ": unknown key '" << it.key() << "' (did you mean '"
                                          << nearestOf(it.key(), allowed) << "'?)");
    ShapeSpec s;
    s.where = where;
    int kinds = int(o.contains("mesh")) + int(o.contains("vdb")) + int(o.contains("box")) + int(o.contains("sphere"));
    if (kinds != 1)
        CLOUD_THROW(ValueError, where << ": expected exactly one of \"mesh\", \"vdb\", \"box\", \"sphere\"");
    if (o.contains("mesh") || o.contains("vdb")) {
        const char* k = o.contains("mesh") ? "mesh" : "vdb";
        if (!o[k].is_string() || o[k].get<std::string>().empty())
            CLOUD_THROW(ValueError, where << "." << k << ": expected a file path string");
        s.kind = o.contains("mesh") ? ShapeSpec::Kind::Mesh : ShapeSpec::Kind::Vdb;
        s.path = resolve(baseDir, expandEnv(o[k].get<std::string>(), where + "." + k));
    } else if (o.contains("box")) {
        s.kind = ShapeSpec::Kind::Box;
        const json& b = o["box"];
        if (!b.is_object() || !b.contains("min") || !b.contains("max") || b.size() != 2)
            CLOUD_THROW(ValueError, where << ".box: expected {\"min\": [x,y,z], \"max\": [x,y,z]}");
        s.lo = vec3(b["min"], where + ".box.min");
        s.hi = vec3(b["max"], where + ".box.max");
        if (!(s.hi.x > s.lo.x && s.hi.y > s.lo.y && s.hi.z > s.lo.z))
            CLOUD_THROW(ValueError, where << ".box: max must exceed min on every axis");
    } else {
        s.kind = ShapeSpec::Kind::Sphere;
        const json& b = o["sphere"];
        if (!b.is_object() || !b.contains("center") || !b.contains("radius") || b.size() != 2)
            CLOUD_THROW(ValueError, where << ".sphere: expected {\"center\": [x,y,z], \"radius\": r}");
        s.centre = vec3(b["center"], where + ".sphere.center");
        s.radius = float(number(b["radius"], where + ".sphere.radius"));
        if (!(s.radius > 0)) CLOUD_THROW(ValueError, where << ".sphere.radius: expected a number > 0 (metres)");
    }
    if (o.contains("scale")) {
        s.placement.scale = number(o["scale"], where + ".scale");
        if (!(s.placement.scale > 0)) CLOUD_THROW(ValueError, where << ".scale: expected a number > 0");
    }
    if (o.contains("fit")) {
        s.placement.fit = number(o["fit"], where + ".fit");
        if (!(s.placement.fit >= 0)) CLOUD_THROW(ValueError, where << ".fit: expected a number >= 0 (metres)");
    }
    if (o.contains("translate")) s.placement.translate = vec3(o["translate"], where + ".translate");
    if (o.contains("up_axis")) {
        if (!o["up_axis"].is_string()) CLOUD_THROW(ValueError, where << ".up_axis: expected \"x\", \"y\" or \"z\"");
        s.placement.upAxis = o["up_axis"].get<std::string>();
        if (s.placement.upAxis != "x" && s.placement.upAxis != "y" && s.placement.upAxis != "z")
            CLOUD_THROW(ValueError, where << ".up_axis: '" << s.placement.upAxis << "': expected x, y or z");
    }
    if (s.kind != ShapeSpec::Kind::Mesh && (o.contains("up_axis") || o.contains("fit") || o.contains("scale")) &&
        s.kind != ShapeSpec::Kind::Vdb)
        CLOUD_THROW(ValueError, where << ": scale, fit and up_axis apply to meshes only");
    if (s.kind == ShapeSpec::Kind::Vdb && (o.contains("up_axis") || o.contains("fit") || o.contains("scale")))
        CLOUD_THROW(ValueError, where << ": a vdb shape can only be translated (its voxels fix its scale)");
    if (s.kind == ShapeSpec::Kind::Box) s.lo += s.placement.translate, s.hi += s.placement.translate;
    if (s.kind == ShapeSpec::Kind::Sphere) s.centre += s.placement.translate;
    return s;
}

void flattenParams(const json& o, const std::string& prefix, ParamSet& params, const std::string& file) {
    for (auto it = o.begin(); it != o.end(); ++it) {
        const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
        if (prefix.empty() && (it.key() == "sources" || it.key() == "targets")) continue;
        const json& v = it.value();
        if (v.is_object()) {
            // Only objects that are parameter groups (some parameter starts with "name.").
            bool group = false;
            for (const auto& p : paramTable()) group |= p.name.rfind(name + ".", 0) == 0;
            // Not a parameter group: an empty object is reported here, a non-empty one at its
            // first leaf, where the whole dotted name finds the nearest parameter.
            if (!group && v.empty())
                CLOUD_THROW(ValueError,
                            file << ": unknown key '" << name << "' (did you mean '" << nearestParam(name) << "'?)");
            flattenParams(v, name, params, file);
            continue;
        }
        const ParamInfo* p = findParam(name);
        if (!p)
            CLOUD_THROW(ValueError,
                        file << ": unknown key '" << name << "' (did you mean '" << nearestParam(name) << "'?)");
        std::string text;
        switch (p->kind) {
            case ParamKind::Float:
                if (!v.is_number())
                    CLOUD_THROW(ValueError, file << ": key '" << name << "': expected a number in " << p->unit
                                                 << ", got " << typeName(v));
                text = v.dump();
                break;
            case ParamKind::Int:
                if (!v.is_number_integer())
                    CLOUD_THROW(ValueError, file << ": key '" << name << "': expected an integer, got " << typeName(v));
                text = v.dump();
                break;
            case ParamKind::Bool:
                if (!v.is_boolean())
                    CLOUD_THROW(ValueError,
                                file << ": key '" << name << "': expected true or false, got " << typeName(v));
                text = v.get<bool>() ? "true" : "false";
                break;
            case ParamKind::Choice:
            case ParamKind::String:
                if (!v.is_string())
                    CLOUD_THROW(ValueError, file << ": key '" << name << "': expected a string, got " << typeName(v));
                text = v.get<std::string>();
                break;
        }
        params.set(name, text, file);
    }
}

}  // namespace

ShapeSpec ShapeSpec::box(const Vec3f& lo, const Vec3f& hi, const std::string& where) {
    ShapeSpec s;
    s.kind = Kind::Box;
    s.lo = lo, s.hi = hi, s.where = where;
    return s;
}

ShapeSpec ShapeSpec::sphere(const Vec3f& centre, float radius, const std::string& where) {
    ShapeSpec s;
    s.kind = Kind::Sphere;
    s.centre = centre, s.radius = radius, s.where = where;
    return s;
}

std::string ShapeSpec::key() const {
    std::ostringstream os;
    os.precision(9);
    switch (kind) {
        case Kind::Mesh:
            os << "mesh:" << path << "|" << placement.upAxis << "|" << placement.fit << "|" << placement.scale << "|"
               << placement.translate.x << "," << placement.translate.y << "," << placement.translate.z;
            break;
        case Kind::Vdb:
            os << "vdb:" << path << "|" << placement.translate.x << "," << placement.translate.y << ","
               << placement.translate.z;
            break;
        case Kind::Box:
            os << "box:" << lo.x << "," << lo.y << "," << lo.z << "|" << hi.x << "," << hi.y << "," << hi.z;
            break;
        case Kind::Sphere:
            os << "sphere:" << centre.x << "," << centre.y << "," << centre.z << "|" << radius;
            break;
    }
    return os.str();
}

ShapeSpec parseShapeJson(const std::string& text, const std::string& baseDir, const std::string& where) {
    json o;
    try {
        o = json::parse(text);
    } catch (const json::exception& e) {
        CLOUD_THROW(ValueError, where << ": malformed shape JSON: " << e.what());
    }
    return parseShape(o, baseDir, where, false);
}

Scene parseScene(const std::string& text, const std::string& path) {
    // Nesting depth first (found by fuzzing: 5,000 nested objects overflow recursive walks).
    {
        int depth = 0;
        bool inString = false, escaped = false;
        std::size_t line = 1, col = 0;
        for (char ch : text) {
            ++col;
            if (ch == '\n') ++line, col = 0;
            if (inString) {
                if (escaped)
                    escaped = false;
                else if (ch == '\\')
                    escaped = true;
                else if (ch == '"')
                    inString = false;
                continue;
            }
            if (ch == '"')
                inString = true;
            else if (ch == '{' || ch == '[') {
                if (++depth > 32)
                    CLOUD_THROW(ValueError, path << ":" << line << ":" << col
                                                 << ": nesting deeper than 32 levels (a scene needs 4)");
            } else if (ch == '}' || ch == ']')
                --depth;
        }
    }
    json root;
    try {
        root = json::parse(text);
    } catch (const json::parse_error& e) {
        // Byte offset -> line and column.
        std::size_t line = 1, col = 1;
        for (std::size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
            if (text[i] == '\n')
                ++line, col = 1;
            else
                ++col;
        }
        std::string msg = e.what();
        auto pos = msg.find(": syntax error");
        if (pos == std::string::npos) pos = msg.find("] ");
        CLOUD_THROW(ValueError, path << ":" << line << ":" << col << ": malformed JSON ("
                                     << (pos == std::string::npos ? msg : msg.substr(pos + 2)) << ")");
    } catch (const json::exception& e) {  // e.g. a number too large for a double
        std::string msg = e.what();
        auto pos = msg.find("] ");
        CLOUD_THROW(ValueError,
                    path << ": malformed JSON (" << (pos == std::string::npos ? msg : msg.substr(pos + 2)) << ")");
    }
    if (!root.is_object()) CLOUD_THROW(ValueError, path << ": expected a JSON object at the top level");
    Scene s;
    s.file = path;
    s.baseDir = std::filesystem::path(path).parent_path().string();
    flattenParams(root, "", s.params, path);
    if (!root.contains("sources") || !root["sources"].is_array() || root["sources"].empty())
        CLOUD_THROW(ValueError, path << ": key 'sources': expected a non-empty array of shapes");
    // Free, uncontrolled cloud behaviour (the Kessler microphysics) needs no target.
    const bool freeCloud = s.params.getBool("microphysics.kessler");
    const bool noTargets = !root.contains("targets") || (root["targets"].is_array() && root["targets"].empty());
    if (!(freeCloud && noTargets) &&
        (!root.contains("targets") || !root["targets"].is_array() || root["targets"].empty()))
        CLOUD_THROW(ValueError, path << ": key 'targets': expected a non-empty array of shapes with a frame (or "
                                        "none, with microphysics.kessler on)");
    for (std::size_t i = 0; i < root["sources"].size(); ++i)
        s.sources.push_back(
            parseShape(root["sources"][i], s.baseDir, path + ": sources[" + std::to_string(i) + "]", false));
    for (std::size_t i = 0; !noTargets && i < root["targets"].size(); ++i) {
        const json& t = root["targets"][i];
        const std::string where = path + ": targets[" + std::to_string(i) + "]";
        TargetSpec ts;
        ts.shape = parseShape(t, s.baseDir, where, true);
        if (t.contains("frame")) {
            if (!t["frame"].is_number_integer() || t["frame"].get<long long>() < 0 ||
                t["frame"].get<long long>() > 100000000)
                CLOUD_THROW(ValueError, where << ".frame: expected an integer in [0, 1e8], got " << t["frame"].dump());
            ts.frame = t["frame"].get<int>();
        } else if (i != 0) {
            CLOUD_THROW(ValueError, where << ": key 'frame' is required for every target but the first");
        }
        if (t.contains("arrive")) {
            if (!t["arrive"].is_number_integer() || t["arrive"].get<long long>() <= ts.frame ||
                t["arrive"].get<long long>() > 100000000)
                CLOUD_THROW(ValueError, where << ".arrive: expected an integer frame after the target's frame ("
                                              << ts.frame << "), got " << t["arrive"].dump());
            ts.arrive = t["arrive"].get<int>();
        }
        s.targets.push_back(ts);
    }
    std::stable_sort(s.targets.begin(), s.targets.end(),
                     [](const TargetSpec& a, const TargetSpec& b) { return a.frame < b.frame; });
    s.validate();
    return s;
}

Scene loadScene(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) CLOUD_THROW(IoError, qpath(path) << ": no such scene file");
    std::ifstream is(path);
    if (!is) CLOUD_THROW(IoError, qpath(path) << ": cannot open for reading");
    std::stringstream ss;
    ss << is.rdbuf();
    return parseScene(ss.str(), path);
}

namespace {
json shapeJson(const ShapeSpec& s) {
    json o;
    o["kind"] = int(s.kind);
    o["path"] = s.path;
    o["up_axis"] = s.placement.upAxis;
    o["fit"] = s.placement.fit;
    o["scale"] = s.placement.scale;
    o["translate"] = {s.placement.translate.x, s.placement.translate.y, s.placement.translate.z};
    o["lo"] = {s.lo.x, s.lo.y, s.lo.z};
    o["hi"] = {s.hi.x, s.hi.y, s.hi.z};
    o["centre"] = {s.centre.x, s.centre.y, s.centre.z};
    o["radius"] = s.radius;
    o["where"] = s.where;
    return o;
}
ShapeSpec shapeFrom(const json& o) {
    ShapeSpec s;
    s.kind = ShapeSpec::Kind(o.at("kind").get<int>());
    s.path = o.at("path").get<std::string>();
    s.placement.upAxis = o.at("up_axis").get<std::string>();
    s.placement.fit = o.at("fit").get<double>();
    s.placement.scale = o.at("scale").get<double>();
    auto v = [&](const char* k) {
        return Vec3f(o.at(k)[0].get<float>(), o.at(k)[1].get<float>(), o.at(k)[2].get<float>());
    };
    s.placement.translate = v("translate");
    s.lo = v("lo"), s.hi = v("hi"), s.centre = v("centre");
    s.radius = o.at("radius").get<float>();
    s.where = o.at("where").get<std::string>();
    return s;
}
}  // namespace

std::string sceneToJson(const Scene& sc) {
    json o;
    o["file"] = sc.file;
    o["base_dir"] = sc.baseDir;
    o["params"] = sc.params.values();
    for (const auto& s : sc.sources) o["sources"].push_back(shapeJson(s));
    for (const auto& t : sc.targets) {
        json j = shapeJson(t.shape);
        j["frame"] = t.frame;
        if (t.arrive >= 0) j["arrive"] = t.arrive;
        o["targets"].push_back(j);
    }
    return o.dump();
}

Scene sceneFromJson(const std::string& text, const std::string& where) {
    try {
        json o = json::parse(text);
        Scene sc;
        sc.file = o.at("file").get<std::string>();
        sc.baseDir = o.at("base_dir").get<std::string>();
        for (auto it = o.at("params").begin(); it != o.at("params").end(); ++it)
            sc.params.set(it.key(), it.value().get<std::string>(), where);
        for (const auto& s : o.at("sources")) sc.sources.push_back(shapeFrom(s));
        for (const auto& t : o.at("targets"))
            sc.targets.push_back({t.at("frame").get<int>(), shapeFrom(t), t.value("arrive", -1)});
        return sc;
    } catch (const json::exception& e) {
        CLOUD_THROW(IoError, where << ": corrupt scene record (" << e.what() << ")");
    }
}

void Scene::validate() const {
    const std::string where = file.empty() ? std::string("command line") : file;
    const int frames = params.getInt("frames");
    if (targets.empty() && !params.getBool("microphysics.kessler"))
        CLOUD_THROW(ValueError, where << ": no target (a scene without one needs microphysics.kessler=true)");
    if (!targets.empty() && targets.front().frame != 0)
        CLOUD_THROW(ValueError,
                    where << ": the first target must start at frame 0 (it starts at " << targets.front().frame << ")");
    for (std::size_t i = 0; i < targets.size(); ++i) {
        if (targets[i].frame > frames)
            CLOUD_THROW(ValueError, targets[i].shape.where << ".frame: target switch at frame " << targets[i].frame
                                                           << " is beyond 'frames' = " << frames);
        if (i > 0 && targets[i].frame == targets[i - 1].frame)
            CLOUD_THROW(ValueError, targets[i].shape.where << ".frame: two targets at frame " << targets[i].frame);
        if (targets[i].arrive > frames)
            CLOUD_THROW(ValueError, targets[i].shape.where << ".arrive: arrival frame " << targets[i].arrive
                                                           << " is beyond 'frames' = " << frames);
        if (i + 1 < targets.size() && targets[i].arrive > targets[i + 1].frame)
            CLOUD_THROW(ValueError, targets[i].shape.where << ".arrive: arrival frame " << targets[i].arrive
                                                           << " is after the next target's frame "
                                                           << targets[i + 1].frame);
    }
    if (sources.empty()) CLOUD_THROW(ValueError, where << ": no source");
}

}  // namespace cloud
