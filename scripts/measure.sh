# Helpers the measuring scripts share (sourced by compare-reference.sh and speedup-since.sh).

# in_range NAME VALUE LO HI: exits 2, naming NAME and the range, unless VALUE is an integer
# from LO to HI.
in_range() {
  [[ $2 =~ ^[0-9]+$ ]] && (($2 >= $3 && $2 <= $4)) ||
    { echo "$1 must be an integer from $3 to $4 (got '$2')" >&2; exit 2; }
}

# The median of the numbers on standard input (separated by spaces or lines).
median() { tr ' ' '\n' | sed '/^$/d' | sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
