#!/usr/bin/env bash
# micropython-src.sh - MicroPython's sources for the board builds, unpacked into DEST.
#
#   tools/micropython-src.sh TARBALL SHA256 DEST
#
# From TARBALL (the vendored micropython-1.28.0-src.tar.gz) when it exists, after checking its
# sha256; otherwise a pinned shallow git clone of the same tag (v1.28.0, commit e0e9fbb17ed6).
# The builds need no git submodule (no FAT, btree, ffi, ssl, micropython-lib: tools/boards.mk).
set -euo pipefail
tarball=$1 sha=$2 dest=$3
tag=v1.28.0
commit=e0e9fbb17ed6
rm -rf "$dest" "$dest.part"
if [[ -f $tarball ]]; then
  got=$(sha256sum "$tarball" | cut -d' ' -f1)
  if [[ $got != "$sha" ]]; then
    echo "micropython-src.sh: $tarball has sha256 $got, expected $sha" >&2
    exit 1
  fi
  mkdir -p "$dest.part"
  tar -xzf "$tarball" -C "$dest.part" --strip-components=1
else
  echo "micropython-src.sh: $tarball not found; cloning MicroPython $tag" >&2
  git clone -q --depth 1 --branch "$tag" https://github.com/micropython/micropython.git "$dest.part"
  head=$(git -C "$dest.part" rev-parse HEAD)
  if [[ $head != "$commit"* ]]; then
    echo "micropython-src.sh: $tag is commit $head, expected $commit" >&2
    exit 1
  fi
fi
mv "$dest.part" "$dest"
