"""Experiments, runners, results, reports and the ``airsar`` command line (DESIGN.md section 4)."""
