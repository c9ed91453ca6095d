"""What a run is asked to do: experiment files (validated whole before any episode runs) and
the scenario entries they name."""
