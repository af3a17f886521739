"""Time bounds the tests share.

A bound in a test must hold on a machine three times slower than ours and busy
(the CI's machines differ that much); the sharp figures are in the comments,
the benchmarks and the closing notes, never in an assertion.
"""

#: Seconds from a signal (SIGINT, SIGTERM) or Esc to the end of a render. Measured here: 0.003-0.3 s
#: (0.03 s of it stopping worker processes); a NumPy step cannot be interrupted, and the longest of a
#: million-triangle set-up took 1.0-1.6 s on this machine when loaded (1.31 and 1.70 s were seen on CI
#: machines against a 1.0 s bound).
STOP_SECONDS = 3.0
