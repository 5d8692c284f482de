#!/usr/bin/env bash
# scripts/fetch_meshes.sh DIR - the optional public test meshes into DIR (your choice, never
# this repository: the Stanford terms forbid shipping their models in a product).
#
#   bash scripts/fetch_meshes.sh ~/cloudmorph-meshes
#   export CLOUD_MESH_DIR=~/cloudmorph-meshes    # the tests and scripts/reproduce.sh look here
#
# Each file comes from the repository that published it, at a fixed commit (raw.githubusercontent.com;
# the Stanford models are the OBJ derivatives the tests were written against, credit: Stanford
# Computer Graphics Laboratory, research use), and is checked against its SHA-256. Three files
# (spot, cube, the low-res bunny) are stored with their texture coordinates and normals removed:
# their download is checked against the git blob id its repository publishes, the change is made
# here, and the result checked against its SHA-256. The two cumulus meshes are made by
# scripts/make_cumulus.py. A file already present with the right checksum is skipped; each is
# written to a temporary name and renamed; a checksum mismatch is refused with a message and
# exit 1 (nothing is left under the file's name).
set -euo pipefail
[ $# -eq 1 ] || { echo "usage: $0 DIR" >&2; exit 2; }
here="$(cd "$(dirname "$0")" && pwd)"
dir="$(realpath -m "$1")"
case "$dir/" in
    "$(cd "$here/.." && pwd)/"*) echo "fetch_meshes: refusing to write into the repository ($dir); pick a folder outside it" >&2; exit 2 ;;
esac
mkdir -p "$dir"

AJ=https://raw.githubusercontent.com/alecjacobson/common-3d-test-models/8a4f8642acaf43f9cd7b67858a1502e1055ef202/data
QT=https://raw.githubusercontent.com/crawforddoran/quartet/a99c049f918d11cc5f7b023ef161b144b198edb5/meshes
OS=https://raw.githubusercontent.com/odedstein/meshes/835213277571d625722d25880c9c3010c6f45a5a/objects
MS=https://raw.githubusercontent.com/rohan-sawhney/mesh-saliency/45bbaaa6742bb562301ed5338a22db9144f8ef8e

# name | sha256 of the file as the tests read it | how: url URL, strip URL GIT_BLOB, or cumulus ARGS
MESHES="
stanford-bunny.obj|1eb35d1e21ce99e5ce911353b6be278990713448dd9e8f5c9387f9de39b32205|url $AJ/stanford-bunny.obj
stanford-bunny-watertight.obj|6cf490920568a92737c837c5ccc2da57166b90c51376408e29bc0f78842b1e2f|url $QT/bunny_watertight.obj
stanford-bunny-lowres-closed.obj|f68498c1197315ea380f3c6a28703fe9dfa6b0853b047d514297c030b871c8f8|strip $OS/bunny/bunny.obj d3e6a8b317e6dc617adefa2ea5245e6e14c8db96
stanford-dragon-100k.obj|8b083db39d910640ff73a4c015d1f07c6fb828506c3a56b2274d97673c15756d|url $QT/dragon.obj
stanford-armadillo-50k.obj|adde5cb517a2a83dd1935d56b8ebc5ec9996f4448f5cc2c91412105fa8b43ab5|url $MS/armadillo.obj
spot.obj|4c2a560c006f98f8c5004507eea752677af568f04f6c33d1206e84e377ba6896|strip $AJ/spot.obj 87ecce512bdd6f068d5c636268da700643e1761c
torus.obj|f7ae0f03f26c952d208658ba70923687f67ddc7351adf15f91da7aa61dbcd119|url $OS/torus/torus.obj
sphere.obj|7597506db883cf4f6a2153b0bdf09502dde0b2dbaac1f364c483ac3376478ff6|url $OS/sphere/sphere.obj
cube.obj|7e31fe1bee1cee820f68b3899408e8002d69c0b4c9008c6e20fcbe3341b86eb2|strip $OS/cube/cube.obj 889553708c86c1f0114dd28cba27902874f29e0c
teapot.obj|1b5396fedd74b577e32cef41146582c2f2e1a050d5b4915193c0ac1ad4187ed4|url $AJ/teapot.obj
suzanne.obj|d8684326f9bd8cfc24d3d302c1042fa16f63d2e66e49ed56b413fa20bed271e6|url $AJ/suzanne.obj
cumulus-humilis-procedural.obj|0cd2d172c2e2304ab38eafab51f39790c8613dfa17bb6efa3a5f116c55535e7a|cumulus --seed 4 --level 6
cumulus-congestus-procedural.obj|fdd3faedf65c263f1f418b2fd67841a7bfcf4b379575eb5b99ee558c58e648de|cumulus --seed 4 --level 6 --tall
"

sha256() { sha256sum "$1" | cut -d' ' -f1; }
# The git blob id of a file: SHA-1 of "blob SIZE\0" and the bytes.
gitblob() { { printf 'blob %s\0' "$(wc -c <"$1" | tr -d ' ')"; cat "$1"; } | sha1sum | cut -d' ' -f1; }
download() {
    if command -v curl >/dev/null; then curl -fsSL --retry 3 -o "$2" "$1"
    elif command -v wget >/dev/null; then wget -q -O "$2" "$1"
    else echo "fetch_meshes: needs curl or wget" >&2; return 1; fi
}
# Positions and faces only: drop vt/vn lines and the /vt/vn parts of face corners.
strip_obj() { sed -e '/^v[tn][[:space:]]/d' -e '/^f[[:space:]]/s#/[0-9/]*##g' "$1" >"$2"; }

failed=0
while IFS='|' read -r name sum how; do
    [ -n "$name" ] || continue
    dest="$dir/$name"
    if [ -f "$dest" ] && [ "$(sha256 "$dest")" = "$sum" ]; then
        echo "fetch_meshes: $name present, checksum correct"
        continue
    fi
    tmp="$dest.part.$$"
    trap 'rm -f "$tmp" "$tmp.orig"' EXIT
    read -r kind arg1 arg2 <<<"$how"
    echo "fetch_meshes: $name ($how)"
    case "$kind" in
        url) download "$arg1" "$tmp" || { echo "fetch_meshes: $name: download failed ($arg1)" >&2; rm -f "$tmp"; failed=1; continue; } ;;
        strip)
            download "$arg1" "$tmp.orig" || { echo "fetch_meshes: $name: download failed ($arg1)" >&2; rm -f "$tmp.orig"; failed=1; continue; }
            got=$(gitblob "$tmp.orig")
            if [ "$got" != "$arg2" ]; then
                echo "fetch_meshes: $name: REFUSED: $arg1 has git blob id $got, expected $arg2" >&2
                rm -f "$tmp.orig"; failed=1; continue
            fi
            strip_obj "$tmp.orig" "$tmp"; rm -f "$tmp.orig" ;;
        cumulus) python3 "$here/make_cumulus.py" "$tmp" ${how#cumulus } >/dev/null ;;
    esac
    got=$(sha256 "$tmp")
    if [ "$got" != "$sum" ]; then
        echo "fetch_meshes: $name: REFUSED: SHA-256 $got, expected $sum (not written)" >&2
        rm -f "$tmp"; failed=1; continue
    fi
    mv -f "$tmp" "$dest"
done <<<"$MESHES"
if [ "$failed" -ne 0 ]; then
    echo "fetch_meshes: some files are missing or refused (above); the tests that need them report skipped" >&2
    exit 1
fi
echo "fetch_meshes: all meshes in $dir; use them with: export CLOUD_MESH_DIR=$dir"
