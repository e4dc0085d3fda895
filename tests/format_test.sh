#!/usr/bin/env bash
# ctest `format`: every C++ source of the repository is as clang-format (.clang-format at
# the root) would write it. Prints each file that is not, with the command that fixes it.
# Usage: tests/format_test.sh SOURCE_DIR [CLANG_FORMAT]
set -euo pipefail
src=${1:?usage: format_test.sh SOURCE_DIR [CLANG_FORMAT]}
clang_format=${2:-clang-format}
if ! command -v "$clang_format" > /dev/null; then
  echo "format_test: '$clang_format' not found (scripts/setup installs clang-format)" >&2
  exit 1
fi
cd "$src"
# Tracked files in a checkout; every C++ file under the project's folders otherwise.
if git rev-parse --is-inside-work-tree > /dev/null 2>&1; then
  mapfile -t files < <(git ls-files '*.cc' '*.h')
else
  mapfile -t files < <(find apps benchmarks envs policies stlgame tests third_party trainers \
    -name '*.cc' -o -name '*.h' | sort)
fi
[ ${#files[@]} -gt 0 ] || { echo "format_test: no C++ files found under $src" >&2; exit 1; }
bad=()
for f in "${files[@]}"; do
  [ -f "$f" ] || continue  # deleted in the work tree, not yet in git
  "$clang_format" --dry-run --Werror "$f" > /dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "format_test: ${#bad[@]} of ${#files[@]} files differ from clang-format's output:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "fix: clang-format -i ${bad[*]}" >&2
  exit 1
fi
echo "format_test: ${#files[@]} files formatted"
