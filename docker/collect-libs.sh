#!/usr/bin/env bash
# Copies programs and the shared libraries they load into a runtime image's tree, so the image
# needs neither -dev packages nor a hand-kept list of runtime packages: the list is what the
# dynamic loader resolves for these very binaries (ldd: every NEEDED, transitively).
#   docker/collect-libs.sh ROOT PROGRAM...
# ROOT/usr/local/bin/PROGRAM, ROOT/usr/local/lib/inkcell/*.so* (the images list it in ld.so.conf.d
# and ldconfig) and ROOT/usr/local/lib/inkcell/MANIFEST: one line per library, 'SONAME DEBIAN-PACKAGE
# VERSION', for provenance (which Debian packages an image carries, e.g. for security notices).
# The C library's own (libc, libm, libpthread, libdl, librt, the loader) come from the base
# image, which must be the same Debian release as the build (bookworm). Fails when a library is
# not found.
set -euo pipefail
root=$1
shift
bin=$root/usr/local/bin lib=$root/usr/local/lib/inkcell
mkdir -p "$bin" "$lib"
libs=()
declare -A seen=()
for prog in "$@"; do
  cp -p "$prog" "$bin/"
  resolved=$(ldd "$prog")
  if grep -q 'not found' <<<"$resolved"; then
    echo "collect-libs: $prog: $(grep 'not found' <<<"$resolved" | head -3 | tr -s ' \t\n' ' ')" >&2
    exit 1
  fi
  while read -r so; do
    case "${so##*/}" in
      libc.so* | libm.so* | libpthread.so* | libdl.so* | librt.so* | ld-linux*) continue ;;
    esac
    [ -n "${seen[${so##*/}]:-}" ] || [ -e "$lib/${so##*/}" ] && continue
    seen[${so##*/}]=1
    libs+=("$so")
  done < <(awk '/=> \//{print $3}' <<<"$resolved")
done
[ ${#libs[@]} -gt 0 ] || exit 0
# Their own times (the package's), so that two stagings of the same libraries are the same
# layer for an image build's cache.
cp -L --preserve=timestamps "${libs[@]}" "$lib/"
# One dpkg -S for all (it reads the whole file database each time it runs). Debian 12 is
# merged-/usr: dpkg knows a library under the path its package shipped (/lib or /usr/lib).
declare -A owner=()
while IFS= read -r line; do
  owner["${line#*: }"]=${line%%: *}
done < <(readlink -f "${libs[@]}" | sed 'p;s|^/usr/lib/|/lib/|' | sort -u |
         xargs dpkg -S 2>/dev/null | grep -v '^diversion' || true)
declare -A version=()
while read -r pkg ver; do
  version[$pkg]=$ver
done < <(dpkg-query -W -f='${binary:Package} ${Version}\n')
mapfile -t real < <(readlink -f "${libs[@]}")
for i in "${!libs[@]}"; do
  r=${real[$i]}
  pkg=${owner[$r]:-${owner[${r/#\/usr\/lib\//\/lib\/}]:-?}}
  pkg=${pkg%%,*}
  echo "${libs[$i]##*/} $pkg ${version[$pkg]:-${version[${pkg%:*}]:-?}}"
done | sort >>"$lib/MANIFEST"
sort -u -o "$lib/MANIFEST" "$lib/MANIFEST"
# The MANIFEST and the directories get the newest library's time too: the same libraries then
# stage to the same bytes and times, which an image build's layer cache finds again.
newest=
for f in "$lib"/*.so*; do
  if [ -z "$newest" ] || [ "$f" -nt "$newest" ]; then newest=$f; fi
done
touch -r "$newest" "$lib/MANIFEST" "$lib" "$root/usr/local/lib"
