#!/usr/bin/env bash
# Builds oneTBB with -fsanitize=thread for the ThreadSanitizer run (scripts/test-sanitizers.sh
# thread). Debian's libtbb is not instrumented, so TSan cannot see the happens-before edges of
# TBB's own synchronisation (a parallel_for's join, a flow-graph hand-off) and reports races
# that are not there. This fetches the source of exactly the installed libtbb-dev version from
# Debian's archive (a private apt state in the build folder: the system's lists are untouched),
# builds only libtbb with TBB's own TBB_SANITIZE=thread option and installs it into
#   ${TSAN_TBB_DIR:-build-tsan-tbb}/install
# The library has the same soname as Debian's (libtbb.so.12), so LD_LIBRARY_PATH makes every
# user of TBB in the process, OpenVDB included, run the instrumented one. Idempotent: a finished
# install of the same version is reused.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)/${TSAN_TBB_DIR:-build-tsan-tbb}"
version="$(dpkg-query -W -f='${Version}' libtbb-dev)"
upstream="${version%%-*}"
stamp="$root/install/.version"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$version" ]; then
  echo "build-tsan-tbb: oneTBB $version with ThreadSanitizer present in $root/install"
  exit 0
fi

mkdir -p "$root/apt/lists/partial" "$root/apt/cache/archives/partial" "$root/src"
cat > "$root/apt/sources.list" <<'EOF'
deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian bookworm main
deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian-security bookworm-security main
deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian bookworm-updates main
EOF
apt_private=(-o "Dir::Etc::SourceList=$root/apt/sources.list" -o "Dir::Etc::SourceParts=-"
  -o "Dir::State::Lists=$root/apt/lists" -o "Dir::Cache=$root/apt/cache"
  -o "APT::Sandbox::User=root")
echo "build-tsan-tbb: fetching the source of onetbb $version"
apt-get "${apt_private[@]}" -qq update
(cd "$root/src" && apt-get "${apt_private[@]}" -qq source --download-only "onetbb=$version")
rm -rf "$root/src/oneTBB-$upstream"
tar -xf "$root/src/onetbb_${upstream}.orig.tar.xz" -C "$root/src"

echo "build-tsan-tbb: building libtbb with -fsanitize=thread"
launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S "$root/src/oneTBB-$upstream" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DTBB_TEST=OFF -DTBB_EXAMPLES=OFF -DTBBMALLOC_BUILD=OFF -DTBB_STRICT=OFF \
  -DTBB_SANITIZE=thread -DCMAKE_INSTALL_PREFIX="$root/install" "${launcher[@]}" >/dev/null
# oneTBB's sources warn a lot under -fsanitize=thread (-Wtsan on its fences): the log keeps them.
if ! cmake --build "$root/build" -j "$(nproc)" > "$root/build.log" 2>&1; then
  tail -n 60 "$root/build.log" >&2
  echo "build-tsan-tbb: the oneTBB build failed (log: $root/build.log)" >&2
  exit 1
fi
cmake --install "$root/build" >/dev/null
echo "$version" > "$stamp"
echo "build-tsan-tbb: installed into $root/install"
