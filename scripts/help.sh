# Sourced by the project's shell scripts right after their header comment, with the
# script's arguments: `-h` or `--help` prints that header (the comment lines after the
# #! line, up to the first line that is not a comment) and exits 0.
if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then
  sed -n '2,/^[^#]/{/^#/{s/^# \{0,1\}//;p}}' "$0"
  exit 0
fi
