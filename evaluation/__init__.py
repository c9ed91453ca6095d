"""Experiments, runners, results, reports and the ``airsar`` command line."""
