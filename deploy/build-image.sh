#!/bin/sh
# Builds the mmt image with buildah and smoke-tests it without a container engine.
#   deploy/build-image.sh [TAG]        (default mmt:latest; run as root)
# 1. A Debian 12 base image, localhost/mmt-debian:12, made with debootstrap from a package
#    mirror (no registry needed), unless it exists: MMT_MIRROR=URL, else the first Debian
#    mirror in this machine's own apt sources (/etc/apt/sources.list, sources.list.d); with
#    neither, the script stops and asks for MMT_MIRROR. MMT_BASE=IMAGE uses another base
#    instead; MMT_ROOTFS_TAR=FILE imports a tar of a debootstrap root instead of debootstrap.
# 2. buildah bud --isolation chroot with deploy/Dockerfile.
# 3. The smoke test: mount the image, run its server from its root with chroot as the image's
#    user, mesh a phantom through it with the image's CLI, check the meshes, draw a preview
#    and a PDF (cairo and its fonts are in the image), stop the server
#    with SIGTERM (it must exit 0), and print the image size.
set -eu
cd "$(dirname "$0")/.."
tag=${1:-mmt:latest}
base=${MMT_BASE:-localhost/mmt-debian:12}

# The mirror this machine's apt uses (one-line "deb URL suite ..." or deb822 "URIs: URL"
# entries), security suites aside: printed, or nothing.
apt_mirror() {
  {
    cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
      awk '$1 == "deb" { u = ""; for (i = 2; i <= NF; i++) if ($i !~ /^\[/ && $i !~ /\]$/) { u = $i; s = $(i + 1); break }
                         if (u != "" && s !~ /security/ && u !~ /security/) print u }'
    for f in /etc/apt/sources.list.d/*.sources; do
      [ -f "$f" ] || continue
      awk 'BEGIN { RS = ""; FS = "\n" }
           { u = ""; s = ""; for (i = 1; i <= NF; i++) { if ($i ~ /^URIs:/) { sub(/^URIs:[ \t]*/, "", $i); split($i, a, " "); u = a[1] }
                                                         if ($i ~ /^Suites:/) s = $i }
             if (u != "" && s !~ /security/ && u !~ /security/) print u }' "$f"
    done
  } | grep -E '^https?://' | head -n 1
}

if [ "$(id -u)" != 0 ]; then echo "build-image.sh: run as root (buildah, chroot)" >&2; exit 1; fi
for tool in buildah chroot; do
  command -v $tool >/dev/null 2>&1 || { echo "build-image.sh: $tool is missing" >&2; exit 1; }
done

if [ -z "${MMT_BASE:-}" ] && ! buildah inspect --type image "$base" >/dev/null 2>&1; then
  echo "== base image $base"
  rootfs=$(mktemp -d)
  if [ -n "${MMT_ROOTFS_TAR:-}" ]; then
    tar -C "$rootfs" -xf "$MMT_ROOTFS_TAR"
  else
    command -v debootstrap >/dev/null 2>&1 || { echo "build-image.sh: debootstrap is missing" >&2; exit 1; }
    mirror=${MMT_MIRROR:-$(apt_mirror)}
    if [ -z "$mirror" ]; then
      echo "build-image.sh: no Debian mirror in this machine's apt sources: set MMT_MIRROR=URL" >&2
      exit 1
    fi
    echo "debootstrap from $mirror"
    debootstrap --variant=minbase bookworm "$rootfs" "$mirror"
  fi
  rm -rf "$rootfs/var/cache/apt/archives/"*.deb "$rootfs/var/lib/apt/lists/"*
  ctr=$(buildah from scratch)
  mnt=$(buildah mount "$ctr")
  tar -C "$rootfs" -cf - . | tar -C "$mnt" -xf -
  buildah umount "$ctr" >/dev/null
  buildah config --cmd /bin/bash --env LANG=C.UTF-8 "$ctr"
  buildah commit --quiet "$ctr" "$base" >/dev/null
  buildah rm "$ctr" >/dev/null
  rm -rf "$rootfs"
fi

echo "== image $tag (base $base)"
buildah bud --isolation chroot --layers=false --build-arg BASE="$base" -f deploy/Dockerfile -t "$tag" .

echo "== smoke test"
ctr=$(buildah from "$tag")
mnt=$(buildah mount "$ctr")
server=""
cleanup() {
  [ -n "$server" ] && kill "$server" 2>/dev/null || true
  umount "$mnt/proc" "$mnt/dev" 2>/dev/null || true
  buildah umount "$ctr" >/dev/null 2>&1 || true
  buildah rm "$ctr" >/dev/null 2>&1 || true
}
trap cleanup EXIT
mount -t proc proc "$mnt/proc"
mount --bind /dev "$mnt/dev"
as_user="chroot --userspec=10001:10001 $mnt env HOME=/work"
# The server binds a free port itself and writes it to a file once it listens.
rm -f "$mnt/work/server.port"
$as_user /usr/local/bin/mmt-server --listen 127.0.0.1:0 --port-file /work/server.port --workers 2 >/dev/null &
server=$!
$as_user /usr/local/bin/mmt phantom mouse /work/mouse.nii.gz
for _ in $(seq 600); do [ -s "$mnt/work/server.port" ] && break; sleep 0.1; done
port=$(cat "$mnt/work/server.port")
$as_user /usr/local/bin/mmt mesh /work/mouse.nii.gz --server "127.0.0.1:$port" --retries 8 \
  --surface /work/mouse.vtu --volume /work/mouse_volume.vtu --report /work/report.json \
  --preview /work/mouse_preview.png --preview-cut y
$as_user /usr/local/bin/mmt render /work/mouse.vtu /work/mouse_render.pdf --view 3d --cut y
test -s "$mnt/work/mouse.vtu" && test -s "$mnt/work/mouse_volume.vtu"
# The pictures: a PNG signature, a PDF header.
head -c 8 "$mnt/work/mouse_preview.png" | od -An -c | grep -q 'P   N   G'
head -c 5 "$mnt/work/mouse_render.pdf" | grep -q '%PDF-'
grep -q '"volume"' "$mnt/work/report.json"
kill -TERM "$server"
wait "$server"
server=""
echo "server stopped cleanly"
echo "== $tag: $(buildah images --format '{{.Size}}' "$tag") (runtime stage)"
