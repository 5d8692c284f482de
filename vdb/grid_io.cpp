#include "vdb/grid_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <climits>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/math/Stats.h>
#include <openvdb/tools/Statistics.h>

#include "libcloud/core/error.h"
#include "libcloud/core/file_cursor.h"
#include "libcloud/core/fileutil.h"

namespace cloud {

namespace {

// A walk over a VDB file's structure before OpenVDB reads it. OpenVDB trusts the counts and
// sizes in the file and allocates from them before it reads (a corrupted string length, metadata
// size or compressed chunk size made it ask for gigabytes: found by fuzzing), so every one of
// them is checked here against the bytes the file actually has. It follows OpenVDB's reader
// (io::File::open, Archive::readGrid, the tree's readTopology/readBuffers and
// io::readCompressedValues) for file format versions 222 to OPENVDB_FILE_VERSION and the
// standard 5-4-3 trees of scalar and vector values; anything else is refused.
class VdbPreflight {
public:
    explicit VdbPreflight(const std::string& path) : path_(path), c_(path) {}

    void run() {
        if (get<int64_t>("the header") != int64_t(openvdb::OPENVDB_MAGIC))
            fail("not a VDB file (no VDB magic number)", false);
        version_ = get<uint32_t>("the header");
        if (version_ < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION || version_ > openvdb::OPENVDB_FILE_VERSION)
            fail("file format version " + std::to_string(version_) + " (this build reads versions " +
                     std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to " +
                     std::to_string(openvdb::OPENVDB_FILE_VERSION) + ")",
                 false);
        skip(8, "the library version");
        const bool offsets = get<uint8_t>("the header") != 0;
        char uuid[36];
        if (!c_.read(uuid, sizeof uuid)) fail("the file ends in the header");
        for (int i = 0; i < 36; ++i) {
            const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
            if (dash ? uuid[i] != '-' : !std::isxdigit(static_cast<unsigned char>(uuid[i])))
                fail("the header's UUID is malformed");
        }
        metaMap("the file metadata", nullptr);
        const int32_t grids = get<int32_t>("the grid count");
        if (grids < 0 || uint64_t(grids) * 36 > c_.remaining())
            fail(std::to_string(grids) + " grids cannot fit in the rest of the file");
        for (int32_t g = 0; g < grids; ++g) grid(offsets);
    }

private:
    [[noreturn]] void fail(const std::string& what, bool where = true) const {
        if (where)
            CLOUD_THROW(IoError, qpath(path_) << ": corrupted VDB file: " << what << " (at byte " << c_.pos() << " of "
                                              << c_.size() << ")");
        CLOUD_THROW(IoError, qpath(path_) << ": not a readable VDB file: " << what);
    }
    template <typename T>
    T get(const char* in) {
        T v;
        if (!c_.read(&v, sizeof v)) fail(std::string("the file ends in ") + in);
        return v;
    }
    void skip(uint64_t n, const std::string& what) {
        if (!c_.skip(n)) fail(what + " (" + std::to_string(n) + " bytes) runs past the end of the file");
    }
    std::string str(const std::string& what) {
        const uint32_t n = get<uint32_t>(what.c_str());
        if (n > (1u << 16) || n > c_.remaining()) fail(what + " claims " + std::to_string(n) + " characters");
        std::string s(n, '\0');
        if (n) c_.read(&s[0], n);
        return s;
    }

    // MetaMap::readMeta. Typed metadata is read at its type's size whatever the stored size
    // says, so the two must agree; strings and unknown types are read at the stored size.
    void metaMap(const std::string& whose, uint64_t* delayedCount) {
        const uint32_t count = get<uint32_t>("a metadata count");
        if (uint64_t(count) * 12 > c_.remaining())
            fail(whose + ": " + std::to_string(count) + " entries cannot fit in the rest of the file");
        for (uint32_t i = 0; i < count; ++i) {
            const std::string name = str(whose + ": a metadata name");
            const std::string type = str(whose + ": the type of metadata '" + name + "'");
            const uint32_t n = get<uint32_t>("a metadata size");
            const std::string what = whose + ": metadata '" + name + "' (" + type + ")";
            if (n > c_.remaining())
                fail(what + " claims " + std::to_string(n) + " bytes but only " + std::to_string(c_.remaining()) +
                     " remain");
            if (type == openvdb::io::DelayedLoadMetadata::staticTypeName()) {
                delayedLoad(what, n, delayedCount);
            } else if (type == openvdb::StringMetadata::staticTypeName() ||
                       !openvdb::Metadata::isRegisteredType(type)) {
                skip(n, what);
            } else {
                const openvdb::Index32 expect = openvdb::Metadata::createMetadata(type)->size();
                if (n != expect)
                    fail(what + " has " + std::to_string(n) + " bytes, expected " + std::to_string(expect));
                skip(n, what);
            }
        }
    }

    // io::DelayedLoadMetadata::readValue: a per-leaf mask byte and compressed size, raw or
    // Blosc-compressed; OpenVDB sizes both from the stored leaf count and the Blosc header.
    void delayedLoad(const std::string& what, uint32_t n, uint64_t* delayedCount) {
        if (n == 0) return;
        const uint64_t end = c_.pos() + n;
        if (n < 12) fail(what + " is too short");
        const uint32_t count = get<uint32_t>("delayed-load metadata");
        auto block = [&](uint64_t elemBytes, uint32_t bytes) {
            const uint64_t raw = uint64_t(count) * elemBytes;
            if (bytes == 0) {
                if (c_.pos() + raw > end) fail(what + ": " + std::to_string(count) + " leaves do not fit in it");
                skip(raw, what);
                return;
            }
            unsigned char hdr[16];
            if (bytes < 16 || c_.pos() + bytes > end || !c_.read(hdr, 16))
                fail(what + ": a malformed compressed block");
            const uint32_t nbytes =
                uint32_t(hdr[4]) | uint32_t(hdr[5]) << 8 | uint32_t(hdr[6]) << 16 | uint32_t(hdr[7]) << 24;
            // OpenVDB pads blocks of under 128 bytes to 128 before compressing them.
            if (nbytes != raw && !(raw < 128 && nbytes == 128))
                fail(what + ": a compressed block of " + std::to_string(nbytes) + " bytes for " +
                     std::to_string(count) + " leaves");
            skip(bytes - 16, what);
        };
        block(sizeof(openvdb::io::DelayedLoadMetadata::MaskType), get<uint32_t>("delayed-load metadata"));
        if (c_.pos() + 4 > end) fail(what + " is too short");
        const uint32_t bytes = get<uint32_t>("delayed-load metadata");
        if (bytes != 0xffffffffu) block(sizeof(openvdb::io::DelayedLoadMetadata::CompressedSizeType), bytes);
        if (c_.pos() > end) fail(what + " is longer than its stored size");
        skip(end - c_.pos(), what);
        if (!delayedCount) fail(what + " outside a grid");
        *delayedCount = std::max<uint64_t>(*delayedCount, count);
    }

    // math::Transform::read: a map type name, then the map's fixed-size fields.
    void map(const std::string& gridName, bool second) {
        const std::string type = str("grid '" + gridName + "': the transform type");
        static const std::pair<const char*, uint64_t> sizes[] = {{"AffineMap", 128},
                                                                 {"UnitaryMap", 128},
                                                                 {"ScaleMap", 120},
                                                                 {"UniformScaleMap", 120},
                                                                 {"TranslationMap", 24},
                                                                 {"ScaleTranslateMap", 144},
                                                                 {"UniformScaleTranslateMap", 144}};
        for (const auto& s : sizes)
            if (type == s.first) return skip(s.second, "grid '" + gridName + "': the transform");
        if (type == "NonlinearFrustumMap" && !second) {
            skip(64, "grid '" + gridName + "': the frustum transform");
            return map(gridName, true);
        }
        fail("grid '" + gridName + "': unknown transform map type '" + type.substr(0, 64) + "'");
    }

    struct Values {
        uint64_t size = 0, halfSize = 0;  // bytes per value, stored as is and as half floats
        bool real = false, half = false;
        uint32_t compression = 0;
    };

    static uint64_t popcount(const std::vector<uint8_t>& mask) {
        uint64_t n = 0;
        for (uint8_t b : mask) n += uint64_t(__builtin_popcount(b));
        return n;
    }

    // io::readCompressedValues for a node of `all` values of which `active` are on.
    void compressedValues(const Values& v, uint64_t all, uint64_t active, uint64_t maskBytes, const std::string& node) {
        const int8_t meta = get<int8_t>("node values");
        if (meta < 0 || meta > 6) fail(node + ": unknown value compression flag " + std::to_string(meta));
        if (meta == 2 || meta == 4 || meta == 5) skip(meta == 5 ? 2 * v.size : v.size, node + ": inactive values");
        if (meta == 3 || meta == 4 || meta == 5) skip(maskBytes, node + ": a selection mask");
        const uint64_t count = ((v.compression & openvdb::io::COMPRESS_ACTIVE_MASK) && meta != 6) ? active : all;
        const bool half = v.half && v.real;
        if (half && count < 1) return;
        const uint64_t bytes = count * (half ? v.halfSize : v.size);
        if (v.compression & (openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ZIP)) {
            const int64_t n = get<int64_t>("a compressed chunk size");
            if (n <= 0) {
                if (n == INT64_MIN || uint64_t(-n) != bytes)
                    fail(node + ": an uncompressed chunk of " + std::to_string(n == INT64_MIN ? 0 : -n) +
                         " bytes, expected " + std::to_string(bytes));
                skip(uint64_t(-n), node + ": values");
            } else {
                if (uint64_t(n) > c_.remaining())
                    fail(node + ": a compressed chunk of " + std::to_string(n) + " bytes but only " +
                         std::to_string(c_.remaining()) + " remain");
                skip(uint64_t(n), node + ": values");
            }
        } else {
            skip(bytes, node + ": values");
        }
    }

    std::vector<uint8_t> mask(uint64_t bytes, const std::string& what) {
        std::vector<uint8_t> m(bytes);
        if (bytes > c_.remaining() || !c_.read(m.data(), bytes)) fail("the file ends in " + what);
        return m;
    }

    // InternalNode::readTopology (log2 5, then 4), down to the leaves' value masks.
    void internal(const Values& v, int log2, const std::string& gridName) {
        const uint64_t values = uint64_t(1) << (3 * log2), maskBytes = values / 8;
        const std::string node = "grid '" + gridName + "': an internal node";
        const auto children = mask(maskBytes, node + "'s child mask");
        const auto active = mask(maskBytes, node + "'s value mask");
        compressedValues(v, values, popcount(active), maskBytes, node);
        const uint64_t n = popcount(children);
        if (n * (log2 == 5 ? 2 * 512 : 64) > c_.remaining())
            fail(node + ": " + std::to_string(n) + " children cannot fit in the rest of the file");
        for (uint64_t i = 0; i < n; ++i) {
            if (log2 == 5)
                internal(v, 4, gridName);
            else
                leafMasks_.push_back(mask(64, "grid '" + gridName + "': a leaf's value mask"));
        }
    }

    void grid(bool offsets) {
        const std::string name = str("a grid name");
        const std::string shown = name.substr(0, name.find('\x1e')).substr(0, 64);
        std::string type = str("grid '" + shown + "': the grid type");
        const std::string instanceOf = str("grid '" + shown + "': the instance parent");
        const int64_t gridPos = get<int64_t>("a grid descriptor"), blockPos = get<int64_t>("a grid descriptor"),
                      endPos = get<int64_t>("a grid descriptor");
        if (offsets) {
            // An instance has no blocks of its own: OpenVDB leaves its block offset at 0.
            const bool blocksOk = instanceOf.empty() ? blockPos >= gridPos && endPos >= blockPos : blockPos == 0;
            if (gridPos != int64_t(c_.pos()) || !blocksOk || endPos < gridPos || uint64_t(endPos) > c_.size())
                fail("grid '" + shown + "': grid offsets " + std::to_string(gridPos) + ", " + std::to_string(blockPos) +
                     ", " + std::to_string(endPos) + " do not fit the file");
        }
        Values v;
        const std::string halfSuffix = "_HalfFloat";
        if (type.size() > halfSuffix.size() &&
            type.compare(type.size() - halfSuffix.size(), halfSuffix.size(), halfSuffix) == 0) {
            v.half = true;
            type.resize(type.size() - halfSuffix.size());
        }
        static const struct {
            const char* type;
            uint64_t size, halfSize;
            bool real;
        } kinds[] = {{"Tree_float_5_4_3", 4, 2, true},   {"Tree_double_5_4_3", 8, 2, true},
                     {"Tree_vec3s_5_4_3", 12, 6, true},  {"Tree_vec3d_5_4_3", 24, 6, true},
                     {"Tree_int32_5_4_3", 4, 4, false},  {"Tree_int64_5_4_3", 8, 8, false},
                     {"Tree_vec3i_5_4_3", 12, 12, false}};
        for (const auto& k : kinds)
            if (type == k.type) v.size = k.size, v.halfSize = k.halfSize, v.real = k.real;
        if (!v.size)
            fail("grid '" + shown + "' has type '" + type.substr(0, 64) +
                     "' (cloudmorph reads float, double, int32, int64 and vec3 grids)",
                 false);
        v.compression = get<uint32_t>("a grid's compression flags");
        uint64_t delayed = 0;
        metaMap("grid '" + shown + "'", &delayed);
        map(shown, false);
        if (!instanceOf.empty()) {
            if (offsets && int64_t(c_.pos()) != endPos)
                fail("grid '" + shown + "': the grid does not end at its end offset");
            return;
        }
        // Tree::readTopology, RootNode::readTopology.
        if (get<int32_t>("a tree") != 1) fail("grid '" + shown + "': a tree with other than one buffer");
        skip(v.size, "grid '" + shown + "': the background value");
        const uint32_t tiles = get<uint32_t>("a tree"), children = get<uint32_t>("a tree");
        if (double(tiles) * double(13 + v.size) + double(children) * (12 + 2 * 4096) > double(c_.remaining()))
            fail("grid '" + shown + "': " + std::to_string(tiles) + " tiles and " + std::to_string(children) +
                 " children cannot fit in the rest of the file");
        std::set<std::array<int32_t, 3>> keys;
        for (uint32_t i = 0; i < tiles; ++i) {
            std::array<int32_t, 3> k;
            if (!c_.read(k.data(), 12)) fail("the file ends in a root tile");
            skip(v.size, "grid '" + shown + "': a root tile");
            if (get<uint8_t>("a root tile") > 1) fail("grid '" + shown + "': a root tile's active flag is not 0 or 1");
            if (!keys.insert(k).second) fail("grid '" + shown + "': two root tiles at one position");
        }
        leafMasks_.clear();
        std::array<int32_t, 3> last{};
        for (uint32_t i = 0; i < children; ++i) {
            std::array<int32_t, 3> k;
            if (!c_.read(k.data(), 12)) fail("the file ends in a root child");
            // OpenVDB reads the children's buffers in key order, so they must be stored in it.
            if ((i > 0 && !(last < k)) || keys.count(k)) fail("grid '" + shown + "': root children out of order");
            last = k;
            internal(v, 5, shown);
        }
        if (offsets && int64_t(c_.pos()) != blockPos)
            fail("grid '" + shown + "': the topology does not end at its block offset");
        if (delayed > leafMasks_.size())
            fail("grid '" + shown + "': delayed-load metadata for " + std::to_string(delayed) +
                 " leaves, the tree has " + std::to_string(leafMasks_.size()));
        // Tree::readBuffers: each leaf's value mask again, then its values.
        for (const auto& m : leafMasks_) {
            const std::string leaf = "grid '" + shown + "': a leaf";
            if (mask(64, leaf + "'s value mask") != m) fail(leaf + "'s value mask differs from its topology");
            compressedValues(v, 512, popcount(m), 64, leaf);
        }
        if (offsets && int64_t(c_.pos()) != endPos)
            fail("grid '" + shown + "': the grid does not end at its end offset");
    }

    const std::string& path_;
    FileCursor c_;
    uint32_t version_ = 0;
    std::vector<std::vector<uint8_t>> leafMasks_;
};

}  // namespace

void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids) {
    openvdb::initialize();
    writeAtomically(path, [&](const std::string& tmp) {
        // Through a stream we own, so that a short write (a full disk) is seen: io::File does
        // not report it on every path.
        std::ofstream os(tmp, std::ios::binary);
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": cannot open for writing");
        try {
            openvdb::io::Stream(os).write(grids);
        } catch (const openvdb::Exception& e) {
            CLOUD_THROW(IoError, qpath(path) << ": cannot write VDB: " << e.what());
        }
        os.flush();
        if (!os) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
        os.close();
        if (os.fail()) CLOUD_THROW(IoError, qpath(path) << ": write failed (disk full?)");
    });
}

openvdb::GridPtrVec readGrids(const std::string& path) {
    openvdb::initialize();
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) CLOUD_THROW(IoError, qpath(path) << ": no such file");
    if (std::filesystem::is_directory(path, ec))
        CLOUD_THROW(IoError, qpath(path) << ": is a directory, expected a VDB file");
    VdbPreflight(path).run();
    try {
        openvdb::io::File file(path);
        file.open(/*delayLoad=*/false);  // every value read here, where the preflight vouched for it
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        return grids ? *grids : openvdb::GridPtrVec();
    } catch (const openvdb::Exception& e) {
        CLOUD_THROW(IoError, qpath(path) << ": not a readable VDB file (" << e.what() << ")");
    } catch (const std::exception& e) {
        CLOUD_THROW(IoError, qpath(path) << ": not a readable VDB file (" << e.what() << ")");
    }
}

openvdb::FloatGrid::Ptr findLevelSet(const openvdb::GridPtrVec& grids, const std::string& path) {
    openvdb::FloatGrid::Ptr found, onlyLs;
    int levelSets = 0;
    for (auto& g : grids) {
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        if (g->getName() == "sdf") {
            if (!f)
                CLOUD_THROW(ValueError, qpath(path) << ": grid 'sdf' is of type " << g->valueType()
                                                    << ", expected a float level set");
            found = f;
        }
        if (f && g->getGridClass() == openvdb::GRID_LEVEL_SET) ++levelSets, onlyLs = f;
    }
    if (!found && levelSets == 1) found = onlyLs;
    if (!found)
        CLOUD_THROW(ValueError, qpath(path) << ": no float level set grid named 'sdf' (found " << grids.size()
                                            << " grid(s); `cloudmorph mesh2sdf` writes one)");
    if (!found->hasUniformVoxels())
        CLOUD_THROW(ValueError, qpath(path) << ": grid '" << found->getName() << "' has non-uniform voxels");
    if (found->activeVoxelCount() == 0)
        CLOUD_THROW(ValueError, qpath(path) << ": grid '" << found->getName() << "' has no active voxels");
    return found;
}

namespace {

template <typename GridT>
void describeScalar(std::ostream& os, const GridT& g) {
    auto ex = openvdb::tools::extrema(g.cbeginValueOn());
    os << "    value range: [" << ex.min() << ", " << ex.max() << "]\n";
}

void describeVector(std::ostream& os, const openvdb::Vec3fGrid& g) {
    double lo = 1e300, hi = -1e300;
    for (auto it = g.cbeginValueOn(); it; ++it) {
        double l = it->length();
        lo = std::min(lo, l), hi = std::max(hi, l);
    }
    if (lo > hi) lo = hi = 0;
    os << "    |value| range: [" << lo << ", " << hi << "]\n";
}

}  // namespace

std::string describeVdb(const std::string& path) {
    openvdb::GridPtrVec grids = readGrids(path);
    std::ostringstream os;
    os << path << ": " << grids.size() << " grid(s)\n";
    for (auto& g : grids) {
        os << "  grid '" << g->getName() << "'\n";
        os << "    type: " << g->valueType() << ", class: " << openvdb::GridBase::gridClassToString(g->getGridClass())
           << "\n";
        openvdb::Vec3d vs = g->voxelSize();
        os << "    voxel size: " << vs[0] << (g->hasUniformVoxels() ? "" : " (non-uniform)") << " m\n";
        openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
        os << "    active voxels: " << g->activeVoxelCount() << "\n";
        if (!bb.empty()) {
            openvdb::Vec3d wlo = g->indexToWorld(bb.min()), whi = g->indexToWorld(bb.max());
            os << "    bbox (index): " << bb.min() << " .. " << bb.max() << "\n";
            os << "    bbox (world, m): " << wlo << " .. " << whi << "\n";
        }
        if (auto f = openvdb::gridConstPtrCast<openvdb::FloatGrid>(g))
            describeScalar(os, *f);
        else if (auto v = openvdb::gridConstPtrCast<openvdb::Vec3fGrid>(g))
            describeVector(os, *v);
        for (auto m = g->beginMeta(); m != g->endMeta(); ++m) {
            const std::string& k = m->first;
            if (k == "class" || k == "name" || k == "file_bbox_min" || k == "file_bbox_max" || k == "file_mem_bytes" ||
                k == "file_voxel_count" || k == "file_compression" || k == "file_delayed_load" ||
                k == "is_saved_as_half_float" || k == "vector_type")
                continue;
            os << "    meta " << k << ": " << m->second->str() << "\n";
        }
    }
    return os.str();
}

}  // namespace cloud
