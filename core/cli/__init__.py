"""The ``groundling`` command line: core commands here, more added by plugins.

Exit status is 0 on success, 1 when a task failed, 2 on bad input (with a
one-line reason on standard error). ``--json`` commands print exactly one JSON
object as the last line of standard output; progress goes to standard error.
"""
