#!/usr/bin/env bash
# Makes the Debian 12 base image the runtime images are built on where no registry serves
# debian:12-slim (this project's machines reach Debian's package archive, not Docker Hub):
# `mmdebstrap --variant=minbase bookworm` from the machine's apt sources (bookworm, updates,
# security), merged /usr without the usrmerge package, without docs, man pages and locales,
# `podman import`ed as localhost/inkcell-base:bookworm-HASH. HASH covers what goes into it (this
# script, the apt sources, the host's libc6 version: the runtime images carry libraries copied
# from this host, which must match the base's C library), so a second run finds the image and
# returns at once; a new tag means a new base. Prints the tag on stdout, progress on stderr.
#   docker/base-image.sh [podman|docker]
set -euo pipefail
engine=${1:-podman}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
sources=()
for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list; do
  [ -f "$f" ] && grep -qE '(^|\s)(deb|Types:.*deb)(\s|$)' "$f" && grep -q 'debian' "$f" &&
    ! grep -qiE 'nodesource|google|docker' "$f" && sources+=("$f")
done
[ ${#sources[@]} -gt 0 ] || { echo "base-image: no Debian apt sources on this machine" >&2; exit 1; }
hash=$( { cat "${BASH_SOURCE[0]}" "${sources[@]}"; dpkg-query -W -f='${Version}' libc6; } |
        sha256sum | cut -c1-12)
tag=localhost/inkcell-base:bookworm-$hash
if "$engine" image exists "$tag" 2>/dev/null || "$engine" image inspect "$tag" >/dev/null 2>&1; then
  echo "base-image: $tag exists" >&2
  echo "$tag"
  exit 0
fi
exec 9>/tmp/inkcell-base-image.lock
flock 9
if "$engine" image inspect "$tag" >/dev/null 2>&1; then echo "$tag"; exit 0; fi
command -v mmdebstrap >/dev/null || { echo "base-image: mmdebstrap is not installed" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
start=$(date +%s)
echo "base-image: mmdebstrap --variant=minbase bookworm (${sources[*]}) ..." >&2
mmdebstrap --quiet --variant=minbase --hook-dir=/usr/share/mmdebstrap/hooks/merged-usr \
  --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
  --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/locale/*' \
  bookworm "$tmp/base.tar" "${sources[@]}" >"$tmp/log" 2>&1 ||
  { tail -30 "$tmp/log" >&2; echo "base-image: mmdebstrap failed" >&2; exit 1; }
"$engine" import --change 'CMD ["/bin/bash"]' "$tmp/base.tar" "$tag" >"$tmp/log" 2>&1 ||
  { cat "$tmp/log" >&2; exit 1; }
echo "base-image: $tag made in $(( $(date +%s) - start )) s ($(du -h "$tmp/base.tar" | cut -f1) tar)" >&2
echo "$tag"
