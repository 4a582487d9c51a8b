#!/usr/bin/env bash
# Installs the C library for C/C++ users under PREFIX (default /usr/local):
# static and shared library, headers, a CMake package (find_package(lumped))
# and a pkg-config file (pkg-config --cflags --libs lumped).
#
#   scripts/install.sh [PREFIX]
#
# LUMPED_LIB_DIR=dir uses libraries already built there instead of building.
set -euo pipefail
cd "$(dirname "$0")/.."
prefix="${1:-/usr/local}"
if [ -z "${LUMPED_LIB_DIR:-}" ]; then
    cargo build --release -p lumped-ffi
    LUMPED_LIB_DIR=target/release
fi
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
mkdir -p "$prefix/lib/pkgconfig" "$prefix/lib/cmake/lumped" "$prefix/include"
cp "$LUMPED_LIB_DIR/liblumped_ffi.a" "$prefix/lib/"
[ -f "$LUMPED_LIB_DIR/liblumped_ffi.so" ] && cp "$LUMPED_LIB_DIR/liblumped_ffi.so" "$prefix/lib/"
cp include/lumped.h include/lumped.hpp "$prefix/include/"
# Static linking by default: a Rust static library needs these system
# libraries (rustc --print native-static-libs).
cat > "$prefix/lib/pkgconfig/lumped.pc" <<PC
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: lumped
Description: Lumped Error tracking of partially visible robots (C ABI)
Version: $version
Cflags: -I\${includedir}
Libs: \${libdir}/liblumped_ffi.a -lgcc_s -lutil -lrt -lpthread -lm -ldl
PC
cat > "$prefix/lib/cmake/lumped/lumpedConfig.cmake" <<CM
# lumped $version: imported target lumped::lumped (static library, C ABI).
get_filename_component(_lumped_prefix "\${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
if(NOT TARGET lumped::lumped)
  add_library(lumped::lumped STATIC IMPORTED)
  set_target_properties(lumped::lumped PROPERTIES
    IMPORTED_LOCATION "\${_lumped_prefix}/lib/liblumped_ffi.a"
    INTERFACE_INCLUDE_DIRECTORIES "\${_lumped_prefix}/include"
    INTERFACE_LINK_LIBRARIES "gcc_s;util;rt;pthread;m;dl")
endif()
set(lumped_VERSION "$version")
unset(_lumped_prefix)
CM
echo "installed lumped $version under $prefix"
