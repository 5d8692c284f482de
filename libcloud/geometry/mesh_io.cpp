#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cctype>
#include <cstring>
#include <fstream>
#include <sstream>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "libcloud/core/error.h"
#include "libcloud/core/file_cursor.h"
#include "libcloud/core/fileutil.h"
#include "libcloud/geometry/mesh.h"

namespace cloud {

Vec3f TriMesh::boundsMin() const {
    Vec3f lo(INFINITY, INFINITY, INFINITY);
    for (const auto& v : vertices) lo = vmin(lo, v);
    return lo;
}

Vec3f TriMesh::boundsMax() const {
    Vec3f hi(-INFINITY, -INFINITY, -INFINITY);
    for (const auto& v : vertices) hi = vmax(hi, v);
    return hi;
}

double TriMesh::area() const {
    double a = 0;
    for (const auto& t : triangles) {
        Vec3f e1 = vertices[t[1]] - vertices[t[0]], e2 = vertices[t[2]] - vertices[t[0]];
        a += 0.5 * double(length(cross(e1, e2)));
    }
    return a;
}

double TriMesh::signedVolume() const {
    double v = 0;
    for (const auto& t : triangles) v += dot(vertices[t[0]], cross(vertices[t[1]], vertices[t[2]])) / 6.0;
    return v;
}

void TriMesh::flip() {
    for (auto& t : triangles) std::swap(t[1], t[2]);
}

namespace {

void appendNode(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, TriMesh& out) {
    aiMatrix4x4 m = parent * node->mTransformation;
    for (unsigned k = 0; k < node->mNumMeshes; ++k) {
        const aiMesh* mesh = scene->mMeshes[node->mMeshes[k]];
        const uint32_t base = uint32_t(out.vertices.size());
        for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
            aiVector3D p = m * mesh->mVertices[i];
            out.vertices.emplace_back(float(p.x), float(p.y), float(p.z));
        }
        // Polygons are fan-triangulated here, not by aiProcess_Triangulate: on malformed PLY
        // faces that step trips an assertion that aborts the process (found by fuzzing).
        for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
            const aiFace& face = mesh->mFaces[f];
            if (face.mNumIndices < 3 || !face.mIndices) continue;  // points and lines
            for (unsigned k = 1; k + 1 < face.mNumIndices; ++k) {
                const unsigned a = face.mIndices[0], b = face.mIndices[k], c = face.mIndices[k + 1];
                if (a >= mesh->mNumVertices || b >= mesh->mNumVertices || c >= mesh->mNumVertices) continue;
                out.triangles.push_back({base + a, base + b, base + c});
            }
        }
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) appendNode(scene, node->mChildren[c], m, out);
}

// PLY scalar types and their sizes in a binary body (0: not a type).
int plyTypeSize(const std::string& t) {
    if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
    if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
    if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
    if (t == "double" || t == "float64") return 8;
    return 0;
}
bool plyIsFloat(const std::string& t) { return t == "float" || t == "float32" || t == "double" || t == "float64"; }
bool plyIsSigned(const std::string& t) {
    return t == "char" || t == "int8" || t == "short" || t == "int16" || t == "int" || t == "int32";
}

struct PlyProperty {
    std::string name, type, countType;  // countType empty: a scalar
};
struct PlyElement {
    std::string name;
    uint64_t count = 0;
    std::vector<PlyProperty> props;
    uint64_t minRecordBytes() const {  // binary: scalars, and list counts with empty lists
        uint64_t n = 0;
        for (const auto& p : props) n += uint64_t(plyTypeSize(p.countType.empty() ? p.type : p.countType));
        return n;
    }
};

// A binary list count as assimp converts it (to unsigned int); false if negative, not whole or too large.
bool plyBinaryCount(const unsigned char* b, const std::string& type, bool bigEndian, uint64_t& out) {
    const int n = plyTypeSize(type);
    unsigned char v[8];
    for (int i = 0; i < n; ++i) v[i] = bigEndian ? b[n - 1 - i] : b[i];
    double d = 0;
    if (type == "float" || type == "float32") {
        float f;
        std::memcpy(&f, v, 4);
        d = f;
    } else if (type == "double" || type == "float64") {
        std::memcpy(&d, v, 8);
    } else {
        uint64_t u = 0;
        for (int i = n - 1; i >= 0; --i) u = (u << 8) | v[i];
        if (plyIsSigned(type) && (u >> (8 * n - 1))) return false;  // negative
        out = u;
        return true;
    }
    if (!(d >= 0 && d <= 4294967295.0) || d != std::floor(d)) return false;
    out = uint64_t(d);
    return true;
}

// An ASCII value token: integers (a sign only for signed types) within the type's range, or a
// plain decimal number for float types. Stricter than assimp's parsers on purpose: each token is
// consumed whole by them too, so both read the same values (and the same list counts).
bool plyAsciiValue(const std::string& t, const std::string& type) {
    if (t.empty()) return false;
    if (plyIsFloat(type)) {
        std::size_t i = (t[0] == '-' || t[0] == '+') ? 1 : 0;
        std::string w = t.substr(i);
        for (auto& c : w) c = char(std::tolower(static_cast<unsigned char>(c)));
        if (w == "nan" || w == "inf" || w == "infinity") return true;
        std::size_t digits = 0;
        while (i < t.size() && std::isdigit(static_cast<unsigned char>(t[i]))) ++i, ++digits;
        if (i < t.size() && t[i] == '.') {
            ++i;
            while (i < t.size() && std::isdigit(static_cast<unsigned char>(t[i]))) ++i, ++digits;
        }
        if (!digits) return false;
        if (i < t.size() && (t[i] == 'e' || t[i] == 'E')) {
            ++i;
            if (i < t.size() && (t[i] == '-' || t[i] == '+')) ++i;
            std::size_t e = 0;
            while (i < t.size() && std::isdigit(static_cast<unsigned char>(t[i]))) ++i, ++e;
            if (!e) return false;
        }
        return i == t.size();
    }
    std::size_t i = (t[0] == '-' && plyIsSigned(type)) ? 1 : 0;
    if (i == t.size() || t.size() - i > 10 || t.find_first_not_of("0123456789", i) != std::string::npos) return false;
    const double v = std::stod(t);
    const int bits = 8 * plyTypeSize(type);
    const double hi = plyIsSigned(type) ? std::ldexp(1.0, bits - 1) - 1 : std::ldexp(1.0, bits) - 1;
    const double lo = plyIsSigned(type) ? -std::ldexp(1.0, bits - 1) : 0;
    return v >= lo && v <= hi;
}

// The body against the header: every declared record must be there, and every list count must
// fit in what is left of the file (binary) or of its line (ASCII). assimp sizes its buffers from
// these counts before reading the values (a 4.7 GB allocation found by fuzzing).
void preflightPlyBinary(const std::string& path, uint64_t bodyStart, bool bigEndian,
                        const std::vector<PlyElement>& elements) {
    const std::string where = qpath(path) + ": PLY element '";
    FileCursor r(path, bodyStart);
    for (const auto& e : elements) {
        const uint64_t rec = e.minRecordBytes();
        if (double(e.count) * double(rec) > double(r.remaining()))
            CLOUD_THROW(IoError, where << e.name << "' declares " << e.count << " records of at least " << rec
                                       << " bytes but only " << r.remaining()
                                       << " bytes remain in the file (truncated, or a corrupted count)");
        bool lists = false;
        for (const auto& p : e.props) lists = lists || !p.countType.empty();
        if (!lists) {
            r.skip(e.count * rec);
            continue;
        }
        for (uint64_t i = 0; i < e.count; ++i)
            for (const auto& p : e.props) {
                if (p.countType.empty()) {
                    if (!r.skip(uint64_t(plyTypeSize(p.type))))
                        CLOUD_THROW(IoError, where << e.name << "' record " << i << ": the file ends in property '"
                                                   << p.name << "' (truncated)");
                    continue;
                }
                unsigned char b[8];
                uint64_t n = 0;
                if (!r.read(b, std::size_t(plyTypeSize(p.countType))))
                    CLOUD_THROW(IoError, where << e.name << "' record " << i << ": the file ends in list '" << p.name
                                               << "' (truncated)");
                if (!plyBinaryCount(b, p.countType, bigEndian, n))
                    CLOUD_THROW(IoError, where << e.name << "' record " << i << ": list '" << p.name
                                               << "' has a negative, fractional or huge count");
                const uint64_t need = n * uint64_t(plyTypeSize(p.type));
                if (need > r.remaining())
                    CLOUD_THROW(IoError, where << e.name << "' record " << i << ": list '" << p.name << "' declares "
                                               << n << " entries (" << need << " bytes) but only " << r.remaining()
                                               << " bytes remain in the file");
                r.skip(need);
            }
    }
}

// One ASCII record's values against its element's properties; `bad` throws with the reason.
template <typename Bad>
void checkPlyAsciiRecord(const std::string& line, const PlyElement& e, const Bad& bad) {
    std::vector<std::string> tok;
    for (std::size_t at = 0;;) {
        at = line.find_first_not_of(" \t", at);
        if (at == std::string::npos) break;
        const std::size_t to = std::min(line.find_first_of(" \t", at), line.size());
        tok.push_back(line.substr(at, to - at));
        at = to;
    }
    std::size_t k = 0;
    for (const auto& p : e.props) {
        if (k >= tok.size()) bad("too few values for property '" + p.name + "'");
        if (p.countType.empty()) {
            if (!plyAsciiValue(tok[k], p.type))
                bad("'" + tok[k].substr(0, 32) + "' is not a " + p.type + " for property '" + p.name + "'");
            ++k;
            continue;
        }
        const std::string& c = tok[k++];
        if (c.empty() || c.size() > 10 || c.find_first_not_of("0123456789") != std::string::npos)
            bad("list '" + p.name + "' count '" + c.substr(0, 32) + "' is not a count");
        const uint64_t n = std::stoull(c);
        if (n > tok.size() - k)
            bad("list '" + p.name + "' declares " + c + " entries but the line holds only " +
                std::to_string(tok.size() - k) + " more values");
        for (uint64_t j = 0; j < n; ++j, ++k)
            if (!plyAsciiValue(tok[k], p.type))
                bad("'" + tok[k].substr(0, 32) + "' is not a " + p.type + " in list '" + p.name + "'");
    }
    if (k != tok.size()) bad(std::to_string(tok.size() - k) + " more values than the header declares");
}

// ASCII: one record per line, as assimp reads them (a blank line would shift its records).
void preflightPlyAscii(const std::string& path, uint64_t size, uint64_t bodyStart,
                       const std::vector<PlyElement>& elements) {
    const std::string where = qpath(path) + ": PLY element '";
    std::ifstream is(path, std::ios::binary);
    is.seekg(std::streamoff(bodyStart));
    std::string line;
    uint64_t lineNo = 0;
    for (const auto& e : elements) {
        // Each record needs at least one character and a separator per property.
        const uint64_t left = size - bodyStart;
        if (double(e.count) * 2.0 * double(e.props.size()) > double(left) + 1.0)
            CLOUD_THROW(IoError, where << e.name << "' declares " << e.count << " records but only " << left
                                       << " bytes of data follow the header (truncated, or a corrupted count)");
        for (uint64_t i = 0; i < e.count; ++i) {
            ++lineNo;
            if (!std::getline(is, line))
                CLOUD_THROW(IoError, where << e.name << "' declares " << e.count << " records but the file ends after "
                                           << i << " (truncated)");
            if (!line.empty() && line.back() == '\r') line.pop_back();
            for (char c : line)
                if (static_cast<unsigned char>(c) < 0x20 && c != '\t')
                    CLOUD_THROW(IoError, where << e.name << "' record " << i << " (data line " << lineNo
                                               << "): a control character in the data");
            checkPlyAsciiRecord(line, e, [&](const std::string& why) {
                CLOUD_THROW(IoError, where << e.name << "' record " << i << " (data line " << lineNo << "): " << why);
            });
        }
    }
}

// The offset of the end_header line in `head`, on a line of its own (inside another token it
// would fool the check).
std::size_t plyHeaderEnd(const std::string& path, const std::string& head) {
    for (std::size_t at = head.find("\nend_header"); at != std::string::npos; at = head.find("\nend_header", at + 1)) {
        const std::size_t after = at + 11;
        if (after >= head.size() || head[after] == '\n' || head[after] == '\r') return at + 1;
    }
    CLOUD_THROW(IoError, qpath(path) << ": PLY header without end_header (truncated or not a PLY file)");
}

bool isOneOf(const std::string& t, std::initializer_list<const char*> words) {
    for (const char* x : words)
        if (t == x) return true;
    return false;
}
bool isPlyInt(const std::string& t) {
    return !t.empty() && t.size() <= 12 && t.find_first_not_of("0123456789") == std::string::npos;
}
bool isPlyType(const std::string& t) {
    return isOneOf(t, {"char", "uchar", "short", "ushort", "int", "uint", "float", "double", "int8", "uint8", "int16",
                       "uint16", "int32", "uint32", "float32", "float64"});
}
bool isPlyName(const std::string& t) {
    return !t.empty() && t.size() <= 64 &&
           t.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-") == std::string::npos;
}
// assimp's header parser reads a comment line as an element ("comment" is accepted in place
// of "element", the next word as its name), ends an element's property list at any line that
// is not a property, and takes an unknown element's count from the leading digits of its
// name. Either would shift its reading of the body against the header (found by fuzzing: a
// list count read from past the data, a 1.3 GB allocation), so what it would misread is
// refused.
bool isPlySemantic(const std::string& t) {
    return isOneOf(t, {"vertex", "face", "tristrips", "edge", "material", "TextureFile"});
}

/// A PLY header read with a strict grammar: assimp's token-based PLY reader loops on headers
/// it half understands (found by fuzzing), so anything else is refused.
struct PlyHeader {
    std::string format;
    std::vector<PlyElement> elements;
};

// One header line's tokens (`w` = tok[0]) into `h`; `element` is the current element.
template <typename Bad>
void readPlyHeaderLine(const std::vector<std::string>& tok, uint64_t size, const std::string& path,
                       std::string& element, PlyHeader& h, const Bad& bad) {
    const std::string& w = tok[0];
    if (w == "comment" || w == "obj_info") {
        if (w == "comment" && tok.size() > 1 &&
            (isPlySemantic(tok[1]) || std::isdigit(static_cast<unsigned char>(tok[1][0]))))
            bad("a comment that reads as an element declaration");
    } else if (w == "format") {
        if (tok.size() != 3 || (tok[1] != "ascii" && tok[1] != "binary_little_endian" && tok[1] != "binary_big_endian"))
            bad("expected: format ascii|binary_little_endian|binary_big_endian VERSION");
        h.format = tok[1];
    } else if (w == "element") {
        if (tok.size() != 3 || !isPlyName(tok[1]) || !isPlyInt(tok[2])) bad("expected: element NAME COUNT");
        if (!isPlySemantic(tok[1]) || tok[1] == "TextureFile")
            bad("unsupported element '" + tok[1] + "' (expected vertex, face, tristrips, edge or material)");
        element = tok[1];
        if (std::stod(tok[2]) > double(size) || std::stod(tok[2]) > 4294967295.0)
            CLOUD_THROW(IoError, qpath(path) << ": PLY declares " << tok[2] << " " << tok[1]
                                             << " elements but the file has only " << size << " bytes");
        h.elements.push_back({tok[1], std::stoull(tok[2]), {}});
    } else if (w == "property") {
        const bool list =
            tok.size() == 5 && tok[1] == "list" && isPlyType(tok[2]) && isPlyType(tok[3]) && isPlyName(tok[4]);
        if (!list && !(tok.size() == 3 && isPlyType(tok[1]) && isPlyName(tok[2])))
            bad("expected: property TYPE NAME or property list T T NAME");
        // assimp sizes list buffers from the data; lists belong to faces only here.
        if (list && element != "face" && element != "tristrips") bad("a list property outside the face element");
        if (h.elements.empty()) bad("a property before the first element");
        if (list)
            h.elements.back().props.push_back({tok[4], tok[3], tok[2]});
        else
            h.elements.back().props.push_back({tok[2], tok[1], ""});
    } else {
        bad("unknown keyword");
    }
}

PlyHeader readPlyHeader(const std::string& path, const std::string& text, uint64_t size) {
    PlyHeader h;
    std::istringstream hs(text);
    std::string line, element, previous;
    int lineNo = 0;
    auto bad = [&](const std::string& why) {
        CLOUD_THROW(IoError,
                    qpath(path) << ": malformed PLY header line " << lineNo << " '" << line << "' (" << why << ")");
    };
    while (std::getline(hs, line)) {
        ++lineNo;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        std::istringstream ls(line);
        std::vector<std::string> tok;
        for (std::string t; ls >> t;) tok.push_back(t);
        if (tok.empty()) bad("a blank line in the header");
        const std::string& w = tok[0];
        if (w == "property" && (previous == "comment" || previous == "obj_info"))
            bad("a property after a comment (assimp would not attach it to its element)");
        previous = w;
        if (lineNo == 1) {
            if (w != "ply" || tok.size() != 1) bad("expected 'ply'");
        } else {
            readPlyHeaderLine(tok, size, path, element, h, bad);
        }
    }
    if (h.format.empty()) CLOUD_THROW(IoError, qpath(path) << ": PLY header without a format line");
    for (const auto& e : h.elements)
        if (e.props.empty() && e.count > 0)
            CLOUD_THROW(IoError, qpath(path) << ": PLY element '" << e.name << "' declares " << e.count
                                             << " records but no properties");
    return h;
}

void preflightPly(const std::string& path, const std::string& head, uint64_t size) {
    const std::size_t end = plyHeaderEnd(path, head);
    const PlyHeader h = readPlyHeader(path, head.substr(0, end), size);
    // The body starts after the end_header line. assimp starts a binary body right after the
    // line's first line-end character, so a CR LF there would shift it by a byte.
    const std::size_t nl = head.find('\n', end + 10);
    if (nl == std::string::npos || nl > end + 11 || (nl == end + 11 && h.format != "ascii"))
        CLOUD_THROW(IoError, qpath(path) << ": PLY end_header line must end in a line feed"
                                         << (h.format != "ascii" ? " (LF, not CR LF, before binary data)" : ""));
    if (h.format == "ascii")
        preflightPlyAscii(path, size, nl + 1, h.elements);
    else
        preflightPlyBinary(path, nl + 1, h.format == "binary_big_endian", h.elements);
}

// Checks before assimp sees the file, for what it handles badly (found by fuzzing): a PLY
// header without end_header hangs its parser; element and list counts beyond what the file
// holds make it allocate gigabytes before it fails.
void preflight(const std::string& path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    std::string ext = fs::path(path).extension().string();
    for (auto& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    std::ifstream is(path, std::ios::binary);
    std::string head(std::min<std::uintmax_t>(size, 65536), '\0');
    is.read(&head[0], std::streamsize(head.size()));
    if (ext == ".ply" || head.compare(0, 4, "ply\n") == 0 || head.compare(0, 5, "ply\r\n") == 0)
        preflightPly(path, head, size);
    if (ext == ".stl" && size >= 84 && head.compare(0, 5, "solid") != 0) {
        uint32_t tris = 0;
        std::memcpy(&tris, head.data() + 80, 4);
        if (84.0 + 50.0 * tris > double(size))
            CLOUD_THROW(IoError, qpath(path) << ": binary STL declares " << tris << " triangles but the file has only "
                                             << size << " bytes");
    }
}

}  // namespace

TriMesh loadMesh(const std::string& path, const MeshPlacement& placement) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::exists(path, ec)) CLOUD_THROW(IoError, qpath(path) << ": no such file");
    if (fs::is_directory(path, ec)) CLOUD_THROW(IoError, qpath(path) << ": is a directory, expected a mesh file");
    {
        std::ifstream probe(path, std::ios::binary);
        if (!probe) CLOUD_THROW(IoError, qpath(path) << ": cannot open for reading");
    }
    preflight(path);
    Assimp::Importer importer;
    // No assimp post-processing at all: its steps trust face indices, and a malformed PLY face
    // made JoinIdenticalVertices read out of bounds (found by fuzzing). appendNode checks the
    // indices, triangulates, and nothing downstream needs shared vertices.
    const aiScene* scene = importer.ReadFile(path, 0);
    if (!scene && std::string(importer.GetErrorString()).find("No meshes") != std::string::npos)
        CLOUD_THROW(ValueError, qpath(path) << ": the mesh has no faces (expected at least one triangle)");
    if (!scene || !scene->mRootNode)
        CLOUD_THROW(IoError, qpath(path) << ": not a mesh file assimp can read (" << importer.GetErrorString() << ")");
    TriMesh mesh;
    mesh.source = path;
    appendNode(scene, scene->mRootNode, aiMatrix4x4(), mesh);
    validateMesh(mesh);
    placeMesh(mesh, placement);
    validateMesh(mesh);
    return mesh;
}

void placeMesh(TriMesh& mesh, const MeshPlacement& pl) {
    const std::string where = mesh.source.empty() ? std::string("mesh") : qpath(mesh.source);
    if (!(pl.scale > 0) || !std::isfinite(pl.scale))
        CLOUD_THROW(ValueError, where << ": scale " << pl.scale << " must be a finite number > 0");
    if (!(pl.fit >= 0) || !std::isfinite(pl.fit))
        CLOUD_THROW(ValueError, where << ": fit " << pl.fit << " must be a finite number >= 0 (metres)");
    if (!isFinite(pl.translate)) CLOUD_THROW(ValueError, where << ": translate must be finite");
    if (pl.upAxis == "z") {
        for (auto& v : mesh.vertices) v = Vec3f(v.x, v.z, -v.y);  // Z-up -> Y-up
    } else if (pl.upAxis == "x") {
        for (auto& v : mesh.vertices) v = Vec3f(-v.y, v.x, v.z);  // X-up -> Y-up
    } else if (pl.upAxis != "y") {
        CLOUD_THROW(ValueError, where << ": up axis '" << pl.upAxis << "': expected one of x|y|z");
    }
    if (pl.fit > 0 && !mesh.vertices.empty()) {
        Vec3f lo = mesh.boundsMin(), hi = mesh.boundsMax(), c = (lo + hi) * 0.5f, e = hi - lo;
        float longest = std::max({e.x, e.y, e.z});
        if (!(longest > 0)) CLOUD_THROW(ValueError, where << ": cannot fit a mesh of zero extent");
        float s = float(pl.fit) / longest;
        for (auto& v : mesh.vertices) v = (v - c) * s;
    }
    for (auto& v : mesh.vertices) v = v * float(pl.scale) + pl.translate;
}

void validateMesh(const TriMesh& mesh) {
    const std::string where = mesh.source.empty() ? std::string("mesh") : qpath(mesh.source);
    if (mesh.triangles.empty())
        CLOUD_THROW(ValueError, where << ": the mesh has no faces (expected at least one triangle)");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        if (!isFinite(mesh.vertices[i]))
            CLOUD_THROW(ValueError, where << ": vertex " << i << " has a NaN or infinite coordinate");
        const Vec3f& v = mesh.vertices[i];
        if (std::fabs(v.x) > 1e7f || std::fabs(v.y) > 1e7f || std::fabs(v.z) > 1e7f)
            CLOUD_THROW(ValueError, where << ": vertex " << i
                                          << " lies beyond 1e7 m from the origin (expected scene "
                                             "coordinates in metres; use --scale/--fit)");
    }
    for (const auto& t : mesh.triangles)
        for (uint32_t k : t)
            if (k >= mesh.vertices.size())
                CLOUD_THROW(ValueError, where << ": a face refers to vertex " << k << " of " << mesh.vertices.size());
    if (!(mesh.area() > 0)) CLOUD_THROW(ValueError, where << ": every face has zero area (expected a surface)");
}

void writeObj(const TriMesh& mesh, const std::string& path) {
    writeAtomically(path, [&](const std::string& tmp) {
        std::ofstream os(tmp);
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        os << "# written by cloudmorph " << CLOUD_VERSION << "\n";
        os.precision(9);
        for (const auto& v : mesh.vertices) os << "v " << v.x << " " << v.y << " " << v.z << "\n";
        for (const auto& t : mesh.triangles) os << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
        os.flush();
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

}  // namespace cloud
