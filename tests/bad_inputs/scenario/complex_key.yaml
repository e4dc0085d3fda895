? [a, b]
: 1
name: x
