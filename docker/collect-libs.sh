#!/usr/bin/env bash
# Copies a program and the shared libraries it loads (except the C library's own) into DEST, so
# the runtime image needs no -dev packages:  docker/collect-libs.sh DEST PROGRAM...
set -euo pipefail
dest=$1
shift
mkdir -p "$dest/bin" "$dest/lib"
for prog in "$@"; do
  cp "$prog" "$dest/bin/"
  ldd "$prog" | awk '/=> \//{print $3}' | while read -r lib; do
    case "$(basename "$lib")" in
      libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*) ;;
      *) cp -Ln "$lib" "$dest/lib/" ;;
    esac
  done
done
