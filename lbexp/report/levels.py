"""The levels every verdict is read at, in one place (no imports: the CLI's option defaults read them
without loading numpy): the level of each paired test and interval, and the power a seed plan asks for."""

# a test's level: "p < ALPHA" and "the interval excludes 0" compare against this one float (1 - 0.95
# is 0.050000000000000044, which the factorial's bootstrap test told apart from 0.05)
ALPHA = 0.05
# the power a plan asks for unless told; report paper states its detectable effects at it
POWER = 0.8
