#!/bin/sh
# Runs a command with its DDS traffic confined to loopback. Cyclone binds 0.0.0.0 even with lo
# selected, so where unshare works (root or user namespaces) the command gets a fresh network
# namespace holding only lo: nothing outside can reach it or be reached. Elsewhere the loopback
# config alone keeps discovery and data on 127.0.0.1.
here=$(cd "$(dirname "$0")" && pwd)
export CYCLONEDDS_URI="file://$here/cyclonedds-loopback.xml"
if command -v unshare >/dev/null 2>&1 && command -v ip >/dev/null 2>&1 && unshare -n true 2>/dev/null; then
  exec unshare -n sh -c 'ip link set lo up && exec "$@"' sh "$@"
fi
exec "$@"
