#!/usr/bin/env bash
# The clang-format check of `make test` (ctest format_check; issue 13 §6).
#   scripts/check_format.sh            every C++ file of the project; exit 1 naming each file
#                                       clang-format would change, with the first lines of the diff
#   scripts/check_format.sh --fix      rewrite those files in place
#   scripts/check_format.sh --self-test  the check itself: a misformatted file must fail it and
#                                       its formatted version must pass
# The style is .clang-format at the top of the checkout. clang-format-14 (Debian 12) is the
# version the style is pinned to: another version formats some constructs differently.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CF="${CLANG_FORMAT:-clang-format-14}"
if ! command -v "$CF" >/dev/null 2>&1; then
  echo "check_format: $CF not found (scripts/deps.sh installs it)" >&2
  exit 1
fi

list_files() {
  cd "$ROOT"
  if git -C "$ROOT" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    git ls-files -- '*.cpp' '*.h'
  else
    find app core devices ui tests bench fuzz \( -name '*.cpp' -o -name '*.h' \) -print | sort
  fi
}

check() {  # check FILE...: 0 when every file is formatted
  local bad=0 f
  for f in "$@"; do
    if ! "$CF" --style=file --dry-run --Werror "$f" >/dev/null 2>&1; then
      echo "check_format: $f is not formatted (scripts/check_format.sh --fix):" >&2
      "$CF" --style=file "$f" | diff -u "$f" - | sed -n '3,14p' >&2 || true
      bad=1
    fi
  done
  return $bad
}

case "${1:-}" in
  --fix)
    cd "$ROOT"
    mapfile -t files < <(list_files)
    "$CF" --style=file -i "${files[@]}"
    ;;
  --self-test)
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    cp "$ROOT/.clang-format" "$tmp/"
    printf 'int  f( int x ){\nreturn x+1 ;}\n' > "$tmp/bad.cpp"
    if check "$tmp/bad.cpp" 2>/dev/null; then
      echo "check_format: self-test FAILED: a misformatted file passed" >&2
      exit 1
    fi
    "$CF" --style=file -i "$tmp/bad.cpp"
    check "$tmp/bad.cpp" || { echo "check_format: self-test FAILED: the formatted file failed" >&2; exit 1; }
    echo "check_format: self-test passed"
    ;;
  "")
    cd "$ROOT"
    mapfile -t files < <(list_files)
    if check "${files[@]}"; then
      echo "check_format: ${#files[@]} files formatted"
    else
      exit 1
    fi
    ;;
  *)
    echo "usage: scripts/check_format.sh [--fix | --self-test]" >&2
    exit 2
    ;;
esac
