"""Experiments, runners, results, reports and the ``airsar`` command line."""

#: the exit status of a command stopped by Ctrl-C or SIGTERM (128 + SIGINT, as shells use)
INTERRUPTED_STATUS = 130
