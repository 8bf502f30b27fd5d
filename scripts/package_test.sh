#!/usr/bin/env bash
# The package test (issue 16 §8), run by ctest as package_install and by `make package`:
#   1. cpack builds the release .deb and its -dbgsym .ddeb in BUILD;
#   2. lintian reports no error (warnings are printed);
#   3. the binaries are stripped, the symbols are in the .ddeb under /usr/lib/debug/.build-id;
#   4. the .deb extracted into a temporary root (dpkg-deb -x, nothing installed on the system)
#      runs: tofgate-cli --version shows the version and this build's git commit, a headless
#      `monitor sim --seconds 2` gates frames, the man pages render without a warning.
# Usage: scripts/package_test.sh BUILD_DIR
set -euo pipefail
BUILD=$(cd "${1:?usage: package_test.sh BUILD_DIR}" && pwd)
fail() { echo "package_test: FAILED: $*" >&2; exit 1; }

cd "$BUILD"
rm -f tofgate_*.deb tofgate-dbgsym_*.ddeb
cpack -G DEB > cpack.log 2>&1 || { tail -n 30 cpack.log >&2; fail "cpack (log: $BUILD/cpack.log)"; }
deb=$(ls tofgate_*_amd64.deb 2>/dev/null | head -n 1)
ddeb=$(ls tofgate-dbgsym_*_amd64.ddeb 2>/dev/null | head -n 1)
[ -n "$deb" ] || fail "no tofgate_*.deb in $BUILD"
[ -n "$ddeb" ] || fail "no tofgate-dbgsym_*.ddeb in $BUILD"
echo "package_test: $deb ($(stat -c %s "$deb") bytes), $ddeb ($(stat -c %s "$ddeb") bytes)"
depends=$(dpkg-deb -f "$deb" Depends)
echo "package_test: Depends: $depends"
for lib in libqt5core5a libvtk9.1 libopenigtlink1.11 libusb-1.0-0 libcholmod3; do
  case "$depends" in *"$lib"*) ;; *) fail "Depends lacks $lib" ;; esac
done

# 2. lintian: no error (it refuses nothing as root, it only says so).
lintian_out=$(lintian --tag-display-limit 0 "$deb" 2>&1 | grep -v '^running with root privileges' || true)
[ -n "$lintian_out" ] && echo "$lintian_out" | sed 's/^/package_test: lintian: /'
if echo "$lintian_out" | grep -q '^E: '; then fail "lintian reports errors"; fi
echo "package_test: lintian: $(echo "$lintian_out" | grep -c '^E: ' || true) errors, $(echo "$lintian_out" | grep -c '^W: ' || true) warnings"

root=$(mktemp -d "${TMPDIR:-/tmp}/tofgate_pkg.XXXXXX")
trap 'rm -rf "$root"' EXIT
dpkg-deb -x "$deb" "$root"
dpkg-deb -x "$ddeb" "$root/dbgsym"

# 3. stripped binaries; their symbols in the .ddeb, by build id.
for b in tofgate-cli tofgate; do
  f="$root/usr/bin/$b"
  [ -x "$f" ] || fail "$b missing from the package"
  if readelf -S "$f" | grep -q '\.debug_info'; then fail "$b is not stripped"; fi
  id=$(readelf -n "$f" | sed -n 's/.*Build ID: \([0-9a-f]*\).*/\1/p')
  [ -n "$id" ] || fail "$b has no build id"
  [ -s "$root/dbgsym/usr/lib/debug/.build-id/${id:0:2}/${id:2}.debug" ] || fail "no debug symbols for $b ($id)"
  echo "package_test: $b: $(stat -c %s "$f") bytes stripped, symbols in the .ddeb (build id $id)"
done
for f in usr/share/man/man1/tofgate.1.gz usr/share/man/man1/tofgate-cli.1.gz usr/share/applications/tofgate.desktop \
         usr/share/icons/hicolor/scalable/apps/tofgate.svg usr/lib/udev/rules.d/60-tofgate-cameras.rules \
         usr/share/doc/tofgate/copyright usr/share/doc/tofgate/changelog.gz; do
  [ -s "$root/$f" ] || fail "$f missing from the package"
done

# 4. run from the extracted root.
expected=$("$BUILD/app/tofgate-cli" --version)
got=$("$root/usr/bin/tofgate-cli" --version) || fail "tofgate-cli --version exited $?"
echo "package_test: $got"
[ "$got" = "$expected" ] || fail "packaged --version '$got', the build says '$expected'"
case "$got" in "tofgate-cli "*" (git "*")") ;; *) fail "--version lacks the version or the git commit: $got" ;; esac
summary=$(cd "$root" && "$root/usr/bin/tofgate-cli" monitor sim --seconds 2 2>/dev/null | tail -n 1) ||
  fail "monitor sim --seconds 2 exited $?"
echo "package_test: monitor: $summary"
frames=$(echo "$summary" | sed -n 's/.*"frames":\([0-9]*\).*/\1/p')
[ -n "$frames" ] && [ "$frames" -ge 20 ] || fail "monitor sim --seconds 2 gated ${frames:-no} frames"
gui=$(QT_QPA_PLATFORM=offscreen "$root/usr/bin/tofgate" --version 2>/dev/null) || fail "tofgate --version exited $?"
echo "package_test: $gui"
case "$gui" in *"(git "*) ;; *) fail "tofgate --version lacks the git commit: $gui" ;; esac
for page in tofgate tofgate-cli; do
  warnings=$(LC_ALL=C.UTF-8 MANWIDTH=100 man --warnings -E UTF-8 -l "$root/usr/share/man/man1/$page.1.gz" 2>&1 >/dev/null || true)
  [ -z "$warnings" ] || fail "man page $page: $warnings"
  LC_ALL=C.UTF-8 MANWIDTH=100 man -l "$root/usr/share/man/man1/$page.1.gz" 2>/dev/null | grep -q "SYNOPSIS" ||
    fail "man page $page does not render"
done
echo "package_test: passed"
