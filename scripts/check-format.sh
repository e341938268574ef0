#!/usr/bin/env bash
# Fails (exit 1) when clang-format would change any C++ file; with --fix, reformats them instead.
set -euo pipefail
cd "$(dirname "$0")/.."

mapfile -t files < <(find bench daemon drivers pipeline tests -type f \( -name '*.cpp' -o -name '*.h' \) | sort)
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  echo "check-format: reformatted ${#files[@]} files"
  exit 0
fi
if ! clang-format --dry-run --Werror "${files[@]}"; then
  echo "check-format: the files above differ from .clang-format; run scripts/check-format.sh --fix" >&2
  exit 1
fi
echo "check-format: ${#files[@]} files clean"
