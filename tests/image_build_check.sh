#!/bin/sh
# The container image, built and smoke-tested (deploy/build-image.sh) where buildah is present
# and we are root; skipped (exit 77) otherwise.
set -eu
if ! command -v buildah >/dev/null 2>&1 || [ "$(id -u)" != 0 ]; then
  echo "skipped: needs buildah and root"
  exit 77
fi
exec "$(dirname "$0")/../deploy/build-image.sh" localhost/mmt:test
